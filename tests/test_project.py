"""The project folder (bench/project.py): which folder, in which order, and what one without a store gets."""

from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import pytest

from bench import project
from bench.cli import main
from bench.devices.arms.calibration import REFERENCE, load_calibration
from bench.errors import UserError
from bench.project import CALIBRATION_DIR_ENV, PROJECT_ENV

CHECKOUT = Path(__file__).resolve().parents[1]
MORPHOLOGY = ["morphology", "--payload-mass", "1.0", "--payload-at", "0.15", "0.0", "--json"]


@pytest.fixture(autouse=True)
def clean(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for name in (PROJECT_ENV, CALIBRATION_DIR_ENV):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.chdir(tmp_path)
    project.choose(None)


def bench(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``bench ARGS`` in this process."""
    with pytest.raises(SystemExit) as exit_:
        main(list(args))
    out, err = capsys.readouterr()
    return int(exit_.value.code or 0), out, err


def test_the_option_then_the_environment_then_the_current_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    here, env, option = (tmp_path / name for name in ("here", "env", "option"))
    for folder in (here, env, option):
        folder.mkdir()
    monkeypatch.chdir(here)
    assert project.current() == project.Project(here, "the current directory")
    monkeypatch.setenv(PROJECT_ENV, str(env))
    assert project.current() == project.Project(env, "$BENCH_PROJECT")
    project.choose(option)
    assert project.current() == project.Project(option, "--project")
    # the rotor store follows the project folder, and $BENCH_CALIBRATION_DIR is more specific than any of them
    assert project.rotor_store() == (option / "calibrations" / "rotor", "project folder from --project")
    monkeypatch.setenv(CALIBRATION_DIR_ENV, str(tmp_path / "store"))
    assert project.rotor_store() == (tmp_path / "store", "$BENCH_CALIBRATION_DIR")
    project.choose(None)
    assert project.current().root == env


def test_a_project_that_is_not_a_folder_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(UserError, match=r"^--project .*nowhere: no such folder$"):
        project.choose(tmp_path / "nowhere")
    (tmp_path / "file").write_text("")
    with pytest.raises(UserError, match=r"file: is not a folder$"):
        project.choose(tmp_path / "file")
    monkeypatch.setenv(PROJECT_ENV, str(tmp_path / "nowhere"))
    with pytest.raises(UserError, match=r"^\$BENCH_PROJECT=.*nowhere: no such folder$"):
        project.check()


def test_bench_project_option_names_the_store_for_one_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lab = tmp_path / "lab"
    lab.mkdir()
    status, out, _err = bench(capsys, "--project", str(lab), "stand", "calibrations")
    store = lab / "calibrations" / "rotor"
    assert status == 0
    assert f"no calibration store at {store} (project folder from --project)" in out
    assert "gamma = 8.9 W/N^1.5" in out  # what the model uses instead
    assert project.current().root == tmp_path  # the choice ended with the command

    status, _out, err = bench(capsys, "--project", str(lab), "stand", "use", "paper-eq23")
    assert status == 2
    assert err == (
        f"error: no calibration store at {store} (project folder from --project): "
        "`bench calibrate` writes the first record there\n"
    )

    shutil.copytree(CHECKOUT / "calibrations" / "rotor", store)
    (store / "current.toml").unlink()
    committed = (CHECKOUT / "calibrations" / "rotor" / "current.toml").read_bytes()
    status, out, _err = bench(capsys, "--project", str(lab), "stand", "use", "paper-eq23")
    assert status == 0 and str(store / "paper-eq23.toml") in out
    assert 'record = "paper-eq23.toml"' in (store / "current.toml").read_text()
    assert (CHECKOUT / "calibrations" / "rotor" / "current.toml").read_bytes() == committed


def test_the_project_store_reaches_the_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, _err = bench(capsys, *MORPHOLOGY)  # an empty project folder: the paper's gamma
    assert status == 0
    paper = json.loads(out)["power_w"]
    store = tmp_path / "lab" / "calibrations" / "rotor"
    store.mkdir(parents=True)
    record = (CHECKOUT / "calibrations" / "rotor" / "paper-eq23.toml").read_text()
    (store / "ours.toml").write_text(record.replace("gamma_w_per_n1_5 = 8.9", "gamma_w_per_n1_5 = 10.0"))
    (store / "current.toml").write_text('record = "ours.toml"\n')
    monkeypatch.setenv(PROJECT_ENV, str(tmp_path / "lab"))
    status, out, _err = bench(capsys, *MORPHOLOGY)
    assert status == 0
    assert json.loads(out)["power_w"] == pytest.approx(paper * 10.0 / 8.9)  # eq (3): P goes as gamma


def test_a_bad_project_option_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = bench(capsys, "--project", str(tmp_path / "nowhere"), *MORPHOLOGY)
    assert (status, out) == (2, "")
    assert err == f"error: --project {tmp_path / 'nowhere'}: no such folder\n"


def test_the_arms_calibration_comes_from_the_project_or_is_the_reference(tmp_path: Path) -> None:
    assert load_calibration() is REFERENCE  # the project folder (the current directory) has none
    committed = CHECKOUT / "calibrations" / "arms.toml"
    assert load_calibration(committed).arms == REFERENCE.arms  # the reference is what the repository holds
    ours = tmp_path / "calibrations" / "arms.toml"
    ours.parent.mkdir()
    ours.write_text(committed.read_text().replace("zero_ticks = 1024", "zero_ticks = 1100", 1))
    cal = load_calibration()
    assert cal.source == str(ours) and cal.arms[0].zero_ticks == 1100 and cal.arms[1:] == REFERENCE.arms[1:]


def test_real_servos_without_their_calibration_are_refused_in_one_line(tmp_path: Path) -> None:
    """A folder without calibrations/arms.toml: the simulated bus falls back to the reference mounting,
    a real bus (serial://, here the simulated bus's pty reached as a real one is) is refused before
    any packet, unless the connection string names a calibration."""
    from bench.connect import open_arms
    from bench.errors import CalibrationError
    from bench.sim.dxl.bus import start_dxl_bus

    with open_arms("sim://") as arms:  # the twin: the reference mounting
        assert arms.servo_ids == REFERENCE.servo_ids
    bus = start_dxl_bus(tmp_path / "dxl", calibration=REFERENCE)
    try:
        with pytest.raises(CalibrationError, match=r"no arm calibration: .*arms\.toml is missing") as err:
            open_arms(f"serial://{bus.port_path}")
        assert err.value.field == "calibration" and "calibration=reference" in str(err.value)
        with open_arms(f"serial://{bus.port_path}?calibration=reference") as arms:
            assert len(arms.poll().theta_meas_rad) == 4
    finally:
        bus.close()


def _sources() -> dict[Path, str]:
    return {p: p.read_text(encoding="utf-8") for p in (CHECKOUT / "bench").rglob("*.py")}


def test_no_module_finds_files_from_its_own_location() -> None:
    found = [str(p.relative_to(CHECKOUT)) for p, text in _sources().items() if "parents[" in text]
    assert found == [], "shipped files: bench.shipped; a lab's files: bench.project"


def _writes_environ(node: ast.AST) -> bool:
    def is_environ(n: ast.AST) -> bool:
        return isinstance(n, ast.Attribute) and n.attr == "environ"

    if isinstance(node, (ast.Assign, ast.AugAssign, ast.Delete)):
        targets = node.targets if isinstance(node, (ast.Assign, ast.Delete)) else [node.target]
        return any(isinstance(t, ast.Subscript) and is_environ(t.value) for t in targets)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
        f = node.func
        return (is_environ(f.value) and f.attr in ("update", "setdefault", "pop", "clear")) or f.attr == "putenv"
    return False


def test_no_module_writes_the_environment() -> None:
    found = [
        f"{p.relative_to(CHECKOUT)}:{n.lineno}"
        for p, text in _sources().items()
        for n in ast.walk(ast.parse(text))
        if _writes_environ(n)
    ]
    assert found == [], "pass the folder explicitly (e.g. calibrate_stand(store=...))"
    assert _writes_environ(ast.parse("os.environ['X'] = '1'").body[0])  # the check sees one
