"""The simulated bench from its spec (bench.sim.build): the spec's checks, and the real-time runner's
catch-up without drift, speed scaling and attached devices."""

from __future__ import annotations

import pytest

from bench.devices.uri import free_udp_port
from bench.errors import UserError
from bench.sim.build import build_sim, sim_spec


class ScriptedClock:
    """Wall times to hand out one by one; past the end it stops the runner."""

    def __init__(self, times: list[float]) -> None:
        self.times, self.i, self.runner = times, 0, None

    def __call__(self) -> float:
        if self.i >= len(self.times):
            self.runner.stop()
            return self.times[-1]
        self.i += 1
        return self.times[self.i - 1]


def runner_with(clock: ScriptedClock, devices=(), **options):
    sitl = build_sim(
        sim_spec(links=[f"udpout://127.0.0.1:{free_udp_port()}"], noise=False, **options), devices=devices
    ).sitl
    sitl._clock = clock
    sitl.server._clock = clock
    clock.runner = sitl
    return sitl


@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_a_late_loop_catches_up_in_batches_and_never_drifts(speed):
    # start, then the wall clock jumps 0.1 s (a stall), then 0.25 s
    clock = ScriptedClock([0.0] + [0.1] * 40 + [0.25] * 60)
    sitl = runner_with(clock, speed=speed)
    try:
        stats = sitl.run()
    finally:
        sitl.close()
    assert stats.steps == round(0.25 * speed / 0.001)  # exactly the steps due at the last clock reading
    assert sitl.vehicle.time_s == pytest.approx(0.25 * speed)
    assert stats.late_iterations >= 2  # the backlogs were worked off in batches of 20 steps, I/O between
    assert 0.05 < stats.max_lag_s <= 0.15


class RecordingDevice:
    """A SimDevice that notes what the runner does with it."""

    name = "probe"

    def __init__(self) -> None:
        self.calls: list[str] = []

    def start(self, vehicle) -> str:
        self.calls.append(f"start:{type(vehicle).__name__}")
        return "probe:/dev/null"

    def poll(self, vehicle) -> None:
        if self.calls[-1] != "poll":
            self.calls.append("poll")

    def stop(self) -> None:
        self.calls.append("stop")


def test_devices_are_started_polled_in_the_loop_and_stopped():
    device = RecordingDevice()
    clock = ScriptedClock([0.0] + [0.01] * 20)
    sitl = runner_with(clock, devices=[device])
    sitl.start_devices()
    try:
        sitl.run()
    finally:
        sitl.close()
    assert sitl.device_links == ["probe:/dev/null"]
    assert device.calls == ["start:SimVehicle", "poll", "stop"]


@pytest.mark.parametrize(
    "options, field",
    [
        ({"speed": 0.0}, "speed"),
        ({"speed": float("nan")}, "speed"),
        ({"seed": -1}, "seed"),
        ({"vehicle": "blimp"}, "vehicle"),
        ({"controller": "pid"}, "controller"),
        ({"firmware": "ardupilot"}, "firmware"),
        ({"payload_mass": float("nan")}, "payload_mass"),
        ({"payload_mass": 3.5}, "payload_mass"),  # the table's 3 kg (bench.bounds.FLIGHT_PAYLOAD)
        ({"payload_mass": 1.0, "payload_at": (0.31, 0.0)}, "payload_at[0]"),
        ({"pickup_mass": 1.0, "pickup_at": (0.0, 3.0)}, "pickup_at[1]"),
        ({"links": ["udpin:127.0.0.1:14540"]}, None),
    ],
)
def test_bad_specs_are_user_errors_naming_the_option(options, field):
    with pytest.raises(UserError) as err:
        sim_spec(**options)
    if field is not None:
        assert err.value.field == field and str(err.value).startswith(field)


def test_errors_name_the_option_as_the_caller_spells_it():
    with pytest.raises(UserError, match=r"^--payload-mass: must be <= 3 kg, got 4$"):
        sim_spec(payload_mass=4.0, label=lambda name: "--" + name.replace("_", "-"))


def test_devices_need_a_link():
    with pytest.raises(UserError, match="need at least one MAVLink link"):
        build_sim(sim_spec(links=()), devices=[RecordingDevice()])


def test_the_spec_builds_the_vehicle_it_names():
    sim = build_sim(sim_spec(vehicle="fixed", payload_mass=1.0, payload_at=(0.0, 0.15), seed=4, links=()))
    assert sim.sitl is None  # no links: a vehicle to step in lockstep
    state = sim.vehicle.state
    assert sim.vehicle.kind == "fixed" and state.mass_kg == pytest.approx(3.0)  # 2 kg vehicle + the payload
    assert state.payload_pos_body_m == pytest.approx((0.0, 0.15))
    assert sim.vehicle.get_param("MQ_CTRL_MODE") == 1.0  # the firmware's default: the adaptive controller
