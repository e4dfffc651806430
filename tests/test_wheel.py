"""The package as a lab gets it: a wheel, installed into a fresh venv, run from a folder that is not the checkout.

The wheel is built from a copy of what its build reads (``pyproject.toml``, ``README.md``, ``bench/`` and the
shipped top-level folders), so the checkout gets no ``build/`` or ``*.egg-info``; without build isolation when
this interpreter has the build backend (the dev extras bring it: offline), else in pip's isolated build
environment. The fresh venv gets the wheel alone (``--no-deps``) and borrows the dependencies from this
interpreter through a ``.pth`` file, whose lines only add a path: the dev venv's editable finder is not
activated there, and ``bench`` must come from the venv's own site-packages. The commands then run in an empty
temporary folder, with no ``PYTHONPATH`` and no ``BENCH_*`` variables, so nothing of the checkout can leak in
but the one recording ``bench replay`` is given by its absolute path.

The trial flies in real time, so this module runs on the flights worker (``REAL_TIME_FLIGHTS``).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import sysconfig
import time
import urllib.request
import zipfile
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

CHECKOUT = Path(__file__).resolve().parents[1]
#: top-level folder -> the globs of it that ship (under bench/shipped/ in the wheel)
SHIPPED = {"trials": "*.toml", "sweeps": "*.toml", "dashboards": "*.rbl", "firmware_params": "*.params"}


@dataclass(frozen=True)
class Installed:
    wheel: Path
    venv: Path
    site: Path
    work: Path  # the empty folder the commands run in (the project folder: it is their current directory)
    env: dict[str, str]

    def run(self, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(self.venv / "bin" / "bench"), *args],
            cwd=self.work,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )


def _can_build_offline() -> bool:
    """Whether this interpreter has the build backend ``pyproject.toml`` asks for (setuptools>=77, wheel)."""
    if importlib.util.find_spec("setuptools") is None or importlib.util.find_spec("wheel") is None:
        return False
    return int(version("setuptools").split(".")[0]) >= 77


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(CHECKOUT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(CHECKOUT / "bench", src / "bench", symlinks=True, ignore=ignore)  # the links stay links
    for folder in SHIPPED:
        shutil.copytree(CHECKOUT / folder, src / folder, ignore=ignore)
    dist = root / "dist"
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", str(src), "-w", str(dist)]
    if _can_build_offline():
        build.insert(4, "--no-build-isolation")
    done = subprocess.run(build, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = dist.glob("morphing_bench-*.whl")

    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=60)
    python = venv / "bin" / "python"
    install = [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps", "--no-index"]
    done = subprocess.run([*install, str(wheel)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # the dependencies, from this interpreter's site-packages: path lines only, nothing imported
    (site / "_dev_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")

    work = root / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("BENCH_")}
    env["PYTHONNOUSERSITE"] = "1"
    return Installed(wheel, venv, site, work, env)


def test_the_wheel_carries_the_shipped_files(installed: Installed) -> None:
    names = set(zipfile.ZipFile(installed.wheel).namelist())
    expected = {f"bench/vehicles/{p.name}" for p in (CHECKOUT / "bench" / "vehicles").glob("*.toml")}
    for folder, pattern in SHIPPED.items():
        files = sorted((CHECKOUT / folder).glob(pattern))
        assert files, f"nothing in {folder}/ to ship"
        expected |= {f"bench/shipped/{folder}/{p.name}" for p in files}
    assert expected <= names, sorted(expected - names)
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    # copies of the checkout's files, not links to them
    with zipfile.ZipFile(installed.wheel) as whl:
        params = whl.read("bench/shipped/firmware_params/morphing_quad.params")
    assert params == (CHECKOUT / "firmware_params" / "morphing_quad.params").read_bytes()


def test_bench_comes_from_the_venv_not_the_checkout(installed: Installed) -> None:
    probe = (
        "import json, bench, bench.shipped as s, bench.project as p; "
        "print(json.dumps({'bench': bench.__file__, 'trials': str(s.TRIALS), 'params': str(s.PARAMS_FILE), "
        "'in_checkout': s.IN_CHECKOUT, 'project': str(p.current().root)}))"
    )
    done = subprocess.run(
        [str(installed.venv / "bin" / "python"), "-c", probe],
        cwd=installed.work,
        env=installed.env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    got = json.loads(done.stdout)
    assert Path(got["bench"]).is_relative_to(installed.site), got["bench"]
    assert Path(got["trials"]) == installed.site / "bench" / "shipped" / "trials"
    assert Path(got["params"]).is_file() and Path(got["params"]).is_relative_to(installed.site)
    assert got["in_checkout"] is False
    assert Path(got["project"]) == installed.work.resolve()


def test_morphology(installed: Installed) -> None:
    done = installed.run("morphology", "--payload-mass", "1.0", "--payload-at", "0.15", "0.0", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    answer = json.loads(done.stdout)
    assert answer["method"] == "exact" and len(answer["theta_deg"]) == 4
    assert all(0.0 <= t <= 90.0 for t in answer["theta_deg"])
    # no calibration store in the project folder: the vehicle spec's gamma (the paper's 8.9), so the
    # morphing beats the X as the paper says
    assert answer["efficiency"] > answer["x_config"]["efficiency"]
    assert answer["power_w"] < answer["x_config"]["power_w"]


def test_a_hover_trial(installed: Installed) -> None:
    done = installed.run("trial", "hover", "--duration", "5", "--json", timeout=150)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout)
    assert summary["aborted"] is None
    assert summary["kind"] == "hover" and summary["samples"] > 20
    assert max(summary["position_error_rms_m"].values()) < 0.5
    # the recording's default place is the project folder (here: the current directory)
    (recording,) = installed.work.glob("trial-hover-*.mcap")
    assert recording.stat().st_size > 10_000


def test_replay_a_shipped_recording(installed: Installed) -> None:
    out = installed.work / "hover.rrd"
    done = installed.run("replay", str(CHECKOUT / "recordings" / "hover.mcap"), "--save", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    assert out.is_file() and out.stat().st_size > 10_000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _get(url: str) -> tuple[int, object]:
    with urllib.request.urlopen(url, timeout=10) as response:
        return response.status, json.loads(response.read())


def test_serve(installed: Installed) -> None:
    port = _free_port()
    server = subprocess.Popen(
        [str(installed.venv / "bin" / "bench"), "serve", "--port", str(port)],
        cwd=installed.work,
        env=installed.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            assert server.poll() is None, server.communicate()[1][-2000:]
            try:
                status, devices = _get(f"http://127.0.0.1:{port}/api/devices")
                break
            except OSError:
                assert time.monotonic() < deadline, "bench serve did not answer in 60 s"
                time.sleep(0.2)
        assert status == 200 and isinstance(devices, dict) and devices
        status, specs = _get(f"http://127.0.0.1:{port}/api/specs")  # the shipped specs, from the wheel
        assert status == 200 and isinstance(specs, dict)
        assert "hover_offset" in specs["trials"] and "paper_hover_grid" in specs["sweeps"]
        status, calibrations = _get(f"http://127.0.0.1:{port}/api/calibrations")  # no store here: empty
        assert status == 200 and calibrations == []
    finally:
        server.send_signal(signal.SIGINT)
        try:
            _out, err = server.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            raise
    assert server.returncode == 0, err[-2000:]
    assert (installed.work / "bench-data" / "jobs.sqlite").is_file()  # its data: in the project folder
