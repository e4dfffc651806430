"""What ships with the package (bench/shipped/): in a checkout, the top-level folders themselves.

The wheel side (the files copied into it, read from a venv outside the checkout) is tests/test_wheel.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench import shipped
from bench.cli import main
from bench.dashboards import blueprints
from bench.errors import SpecError

CHECKOUT = Path(__file__).resolve().parents[1]


def test_in_a_checkout_the_shipped_folders_are_the_top_level_ones() -> None:
    assert shipped.IN_CHECKOUT
    for name in ("trials", "sweeps", "dashboards", "firmware_params"):
        link = CHECKOUT / "bench" / "shipped" / name
        assert link.is_symlink() and str(link.readlink()) == f"../../{name}"
    assert shipped.TRIALS == CHECKOUT / "trials"
    assert shipped.SWEEPS == CHECKOUT / "sweeps"
    assert shipped.DASHBOARDS == CHECKOUT / "dashboards"
    assert shipped.PARAMS_FILE == CHECKOUT / "firmware_params" / "morphing_quad.params"
    assert shipped.VEHICLES == CHECKOUT / "bench" / "vehicles"
    assert shipped.spec_names(shipped.TRIALS) == ["grasp_drop", "hover_offset"]


def test_a_spec_is_a_file_or_the_name_of_a_shipped_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # not the checkout: trials/ is not here
    hover = shipped.TRIALS / "hover_offset.toml"
    for given in ("hover_offset", "hover_offset.toml", "trials/hover_offset.toml"):
        assert shipped.find_spec(given, shipped.TRIALS, "trial spec") == hover
    ours = tmp_path / "hover_offset.toml"  # a file of that name here wins
    ours.write_text("")
    assert shipped.find_spec("hover_offset.toml", shipped.TRIALS, "trial spec") == Path("hover_offset.toml")
    # a path that is not there comes back for its reader to report; a bare unknown name lists the shipped ones
    assert shipped.find_spec("elsewhere/x.toml", shipped.TRIALS, "trial spec") == Path("elsewhere/x.toml")
    assert shipped.find_spec("sweeps/hover_offset.toml", shipped.TRIALS, "trial spec") == Path(
        "sweeps/hover_offset.toml"
    )
    with pytest.raises(SpecError, match=r"^trial spec 'hover': no such file.*\(shipped: grasp_drop, hover_offset\)$"):
        shipped.find_spec("hover", shipped.TRIALS, "trial spec")


def test_the_writers_do_not_rewrite_an_installed_package(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(shipped, "IN_CHECKOUT", False)  # as in a wheel
    before = shipped.PARAMS_FILE.read_bytes()
    with pytest.raises(SystemExit) as exit_:
        main(["params", "generate"])
    assert exit_.value.code == 2
    assert "belongs to the installed package: give -o FILE" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["params", "generate", "--check"])  # reading it is fine
    assert exit_.value.code == 0 and "up to date" in capsys.readouterr().out
    out = tmp_path / "airframe.params"
    with pytest.raises(SystemExit) as exit_:
        main(["params", "generate", "-o", str(out)])
    assert exit_.value.code == 0 and out.read_bytes() == before
    assert shipped.PARAMS_FILE.read_bytes() == before

    with pytest.raises(SystemExit) as exit_:
        blueprints.main([])
    assert exit_.value.code == 2 and "give --dir DIR" in capsys.readouterr().err
    blueprints.main(["--dir", str(tmp_path / "rbl")])
    assert sorted(p.name for p in (tmp_path / "rbl").iterdir()) == ["compare.rbl", "flight.rbl", "stand.rbl"]
