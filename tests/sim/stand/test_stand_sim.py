"""The simulated stand: its physics, its firmware over the pty (spoken to with raw pyserial), its faults."""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import pytest
import serial

from bench.devices.stand import protocol as p
from bench.sim.stand.constants import StandSimParams
from bench.sim.stand.faults import SimFault
from bench.sim.stand.physics import StandPhysics
from bench.sim.stand.server import start_sim_stand


def settle(ph: StandPhysics, throttle_us: float, seconds: float = 1.0, dt: float = 0.005) -> None:
    for _ in range(int(seconds / dt)):
        ph.step(dt, throttle_us)


def test_physics_follows_eq3_with_idle_draw_and_a_sagging_supply() -> None:
    pr = StandSimParams(gamma_w_per_n1_5=9.5, idle_w=2.5)
    ph = StandPhysics(pr, seed=0)
    settle(ph, 2000)
    assert ph.thrust_n == pytest.approx(pr.max_thrust_n, rel=1e-6)
    assert ph.voltage_v * ph.current_a == pytest.approx(9.5 * ph.thrust_n**1.5 + 2.5, rel=1e-9)  # eq (3) + idle
    assert ph.voltage_v == pytest.approx(pr.supply_v - pr.supply_r_ohm * ph.current_a)
    assert ph.voltage_v < pr.supply_v - 1.0  # ~35 A through 0.04 ohm
    r = ph.read(2000)
    omega = r["rpm"] * 2 * math.pi / 60
    assert pr.mu_n_per_rad2_s2 * omega**2 == pytest.approx(ph.thrust_n, rel=0.01)  # eq (2)
    assert ph.thrust_n * pr.torque_per_thrust_m == pytest.approx(
        r["torque_n_m"] + ph.torque_tare_n_m - pr.torque_zero_offset_n_m, abs=0.003
    )


def test_esc_lag_heating_drift_and_creep() -> None:
    ph = StandPhysics(StandSimParams(), seed=1)
    ph.step(0.04, 1800)  # one ESC time constant
    target = ph.params.thrust_command_n(1800)
    assert ph.thrust_n == pytest.approx(target * (1 - math.exp(-1)), rel=1e-6)
    settle(ph, 1800, 30.0, dt=0.05)
    assert ph.temp_c > ph.params.ambient_c + 3
    # the untared load cell reads load + zero offset + drift + creep
    assert ph.raw_thrust_n() - ph.thrust_n == pytest.approx(
        ph.params.thrust_zero_offset_n + ph.params.drift_n_per_s * ph.t_s + ph.creep_n
    )
    assert ph.creep_n > 0.5 * ph.params.creep_frac * ph.thrust_n


def test_stuck_sensor_and_noise_burst() -> None:
    ph = StandPhysics(StandSimParams(), seed=2)
    ph.add_fault(SimFault("stuck", at_s=1.0, channel="thrust_n"))
    ph.add_fault(SimFault("noise_burst", at_s=0.0, duration_s=0.5, magnitude=30))
    burst = []
    for _ in range(100):
        ph.step(0.005, 1600)
        burst.append(ph.read(1600)["thrust_n"])
    settle(ph, 1600, 0.6)
    stuck = []
    for _ in range(50):
        ph.step(0.005, 1600 if len(stuck) < 25 else 1800)
        stuck.append(ph.read(1600)["thrust_n"])
    assert statistics.stdev(burst[50:]) > 10 * ph.params.thrust_noise_n
    assert len(set(stuck)) == 1


def talk(port: serial.Serial, body: str) -> p.Reply:
    port.write(p.frame(body))
    deadline = time.monotonic() + 2
    while time.monotonic() < deadline:
        line = port.readline()
        if not line:
            continue
        msg = p.parse_line(line.rstrip(b"\n"))
        if isinstance(msg, p.Reply):
            return msg
    raise AssertionError(f"no reply to {body}")


def test_firmware_commands_latches_and_limits(tmp_path: Path) -> None:
    link = tmp_path / "stand"
    with start_sim_stand(link, seed=3, time_scale=4.0) as sim:
        assert link.is_symlink() and Path(link.resolve()) == Path(sim.port_path)
        with serial.Serial(str(link), p.BAUD, timeout=0.2) as port:
            assert talk(port, "ID").fields[2] == "SIM-3"
            assert talk(port, "THR,2100").code == p.ERR_RANGE
            assert talk(port, "NOPE").code == p.ERR_UNKNOWN
            assert talk(port, "WDT,5").code == p.ERR_RANGE
            port.write(b"PING*00\n")
            assert p.parse_line(port.readline().rstrip(b"\n")) == p.Reply(False, "?", ("checksum",), p.ERR_CHECKSUM)
            assert talk(port, "WDT,5000").ok and talk(port, "LIM,CUR_MAX,5").ok
            assert talk(port, "THR,1600").ok
            assert talk(port, "TARE").code == p.ERR_BUSY  # motor running
            deadline = time.monotonic() + 3
            event = None
            while event is None and time.monotonic() < deadline:
                line = port.readline()
                if line:
                    msg = p.parse_line(line.rstrip(b"\n"))
                    event = msg if isinstance(msg, p.Event) else None
            assert event is not None and event.kind == "LIM" and event.fields[0] == "CUR_MAX"
            assert float(event.fields[1]) > 5.0
            assert sim.fw.fault and sim.fw.throttle_us == 1000
            assert talk(port, "THR,1300").code == p.ERR_LATCHED
            assert talk(port, "THR,1000").ok  # the safe value always goes through
            assert talk(port, "CLR").ok and talk(port, "LIM,CUR_MAX,60").ok and talk(port, "THR,1300").ok
            stat = talk(port, "STAT")
            assert int(stat.fields[0], 16) & p.FLAG_RUNNING and stat.fields[1] == "1300"
            assert talk(port, "ESTOP").ok and sim.fw.estop and sim.fw.throttle_us == 1000
    assert not link.exists()  # the symlink goes with the sim


def test_sim_clock_runs_faster_than_wall_time() -> None:
    with start_sim_stand(seed=4, time_scale=10.0) as sim:
        t0_wall, t0_sim = time.monotonic(), sim.sim_time_s
        time.sleep(0.5)
        elapsed_sim = sim.sim_time_s - t0_sim
        elapsed_wall = time.monotonic() - t0_wall
    # 10x, or slower if this machine starves the sim thread (its clock slows rather than bursts)
    assert 2.0 < elapsed_sim <= 10.0 * elapsed_wall + 0.05


def test_bench_stand_sim_serves_a_stand_the_driver_identifies_until_sigterm(tmp_path) -> None:
    import signal
    import subprocess
    import sys

    from bench.devices.stand.hw import SerialStand

    link = tmp_path / "stand"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bench.cli", "stand", "sim", "--link", str(link), "--seed", "7", "--gamma", "9.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/") and link.resolve() == Path(port).resolve()
        with SerialStand(str(link)) as stand:
            assert stand.info.serial == "SIM-7"
    finally:
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "Traceback" not in err
    assert not link.exists()  # the symlink goes with the stand
