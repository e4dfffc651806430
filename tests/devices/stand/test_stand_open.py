"""open_stand: connection strings pick the backend; bad ones are one-line user errors."""

from __future__ import annotations

import pytest

from bench.connect import SimSerialStand, open_stand
from bench.devices.stand.hw import SerialStand
from bench.errors import BadConnectionString, DeviceError, RecordingError, UserError


def test_sim_starts_a_simulated_stand_behind_the_real_driver() -> None:
    stand = open_stand("sim://?seed=4&gamma=9.2&time_scale=5&fault=drop&fault_magnitude=0.5")
    try:
        assert isinstance(stand, SimSerialStand) and isinstance(stand, SerialStand)
        assert stand.info.serial == "SIM-4" and stand.sim.params.gamma_w_per_n1_5 == 9.2
        stand.start_stream(200)
        for _ in range(100):
            stand.next_sample()
        assert stand.stats.drops > 10
    finally:
        stand.close()
    assert not stand.sim.running


@pytest.mark.parametrize(
    "uri, match",
    [
        ("sim://?gamma=-1", "gamma"),
        ("sim://?time_scale=abc", "not a number"),
        ("sim://?colour=red", "unknown option"),
        ("sim://?fault=meteor", "fault kind"),
        ("udpin://0.0.0.0:14540", "udpin:// is not accepted here"),
        ("serial://", "needs a path"),
        ("replay://x.mcap?timing=slow", "timing"),
    ],
)
def test_bad_connection_strings(uri: str, match: str) -> None:
    with pytest.raises(BadConnectionString, match=match):
        open_stand(uri)


def test_missing_devices_and_recordings_are_user_errors() -> None:
    with pytest.raises(DeviceError):
        open_stand("serial:///dev/ttyNOPE0")
    with pytest.raises(RecordingError):
        open_stand("replay:///nonexistent/run.mcap")
    assert issubclass(DeviceError, UserError) and issubclass(RecordingError, UserError)
