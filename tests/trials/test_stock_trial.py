"""Trials and the sweep on the stock-PX4 personality (lockstep).

The paper's middle vehicle (morphed arms, the conventional controller) is the stock-PX4 case: its
variant flies ``firmware = "stock"``. Until someone sets ``CA_ROTOR*``, stock PX4's allocation is
the modified firmware's conventional controller (``MQ_CTRL_MODE`` 0) but for the float32 rounding of
the ``CA_ROTOR*`` values (PX4 stores REAL32; the conventional controller takes eq (1) in double), so
the same flight on either gives the same figures to about 1e-8: the independent check here is the
other firmware.
"""

from __future__ import annotations

import pytest

from bench.trials.lockstep import fly_lockstep
from bench.trials.spec import check_spec, parse_trial_spec
from bench.trials.sweep.flights import fly_hover
from bench.trials.sweep.grid import RunKey

SHORT = {"flight": {"hover_s": 8.0, "settle_hold_s": 4.0}, "payload": {"mass_kg": 1.0, "at_m": [0.0, 0.15]}}


def _spec(**top):
    return parse_trial_spec({**SHORT, **top})


@pytest.fixture(scope="module")
def conventional_on_both():
    stock = fly_lockstep(_spec(vehicle="morphing-conventional"))
    modified = fly_lockstep(_spec(vehicle="morphing-conventional", firmware="modified"))
    return stock, modified


def test_the_middle_vehicle_flies_stock_px4_and_morphs(conventional_on_both):
    stock, _modified = conventional_on_both
    assert stock.vehicle.firmware == "stock" and "MQ_CTRL_MODE" not in stock.vehicle.params
    assert stock.companion.mode == "morph" and any(d.move for d in stock.companion.decisions)
    assert all("allocator keeps the geometry" in d.reason for d in stock.companion.decisions if d.move)
    assert stock.summary["aborted"] is None


def test_stock_is_the_modified_conventional_controller_but_for_float32(conventional_on_both):
    stock, modified = conventional_on_both
    assert modified.vehicle.firmware == "modified" and modified.vehicle.params["MQ_CTRL_MODE"] == 0
    for key in ("position_error_rms_3d_m", "mean_power_w", "thrust_spread"):
        assert stock.summary[key] == pytest.approx(modified.summary[key], rel=1e-6), key
    assert stock.vehicle.state.true_pos_ned_m == pytest.approx(modified.vehicle.state.true_pos_ned_m, abs=1e-6)


def test_the_adaptive_vehicle_asked_on_stock_runs_morph_and_says_so():
    notes: list[str] = []
    flown = fly_lockstep(_spec(vehicle="morphing", firmware="stock"), progress=notes.append)
    assert flown.companion.mode == "morph"
    assert sum("lists no MQ_* parameters" in n for n in notes) == 1
    # nothing pushed: the allocator ends on the X geometry the stock firmware boots with
    assert flown.vehicle.allocation_rotors_m == flown.vehicle.fc.model.rotor_xy_m
    x = 0.06 + 0.134 * 0.7071067811865476  # eq (1) at 45 deg: d/2 + l cos 45
    assert [abs(c) for p in flown.vehicle.allocation_rotors_m for c in p] == pytest.approx([x] * 8)


def test_a_sweep_run_records_the_firmware_it_flew():
    spec = check_spec(_spec())
    record = fly_hover(RunKey("morphing-conventional", "+y", 0.15, 1), spec)
    assert record["vehicle"]["firmware"] == "stock" and record["vehicle"]["companion"] == "morph"
