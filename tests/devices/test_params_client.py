"""ParamClient (pymavlink) against the simulated autopilot running in real time on a thread."""

from __future__ import annotations

import os

import pytest

from bench.devices.uri import free_udp_port
from bench.devices.vehicle.mavlink_session import mavutil_device
from bench.devices.vehicle.param_client import ParamClient
from bench.devices.vehicle.params_file import ParamEntry, read_params
from bench.errors import BadConnectionString, DeviceTimeout
from bench.sim.build import build_sim, sim_spec
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS


@pytest.fixture(scope="module")
def sitl():
    """The sim listening on udpin (the client sends first, as to a Pixhawk's companion port)."""
    port = free_udp_port()
    runner = build_sim(sim_spec(links=[f"udpin://127.0.0.1:{port}"], noise=False)).sitl
    with runner:
        yield runner, port


def test_connection_strings():
    assert mavutil_device("udpin://0.0.0.0:14550") == ("udpin:0.0.0.0:14550", 57600)
    assert mavutil_device("udpout://10.0.0.2:14555") == ("udpout:10.0.0.2:14555", 57600)
    assert mavutil_device("serial:///dev/ttyACM0?baud=921600") == ("/dev/ttyACM0", 921600)
    assert mavutil_device("/dev/ttyUSB1") == ("/dev/ttyUSB1", 57600)
    for bad in ("udpin://nohost", "udpin://host:99999", "udpin:127.0.0.1:14550", "radio://0/80", ""):
        with pytest.raises(BadConnectionString):
            mavutil_device(bad)


def test_get_push_and_pull_through_a_udpout_client(sitl, monkeypatch):
    runner, port = sitl
    monkeypatch.delenv("MAVLINK20", raising=False)
    with ParamClient.connect(f"udpout://127.0.0.1:{port}", timeout_s=5) as client:
        # MAVLink 2 is this connection's dialect, not a setting of the whole process
        assert "MAVLINK20" not in os.environ and client.session.wire_protocol == "2.0"
        assert client.target_system == 1 and not client.armed
        assert client.get("NO_SUCH_PARAM", timeout_s=0.2, retries=1) is None
        mass = client.get("MQ_MASS")
        assert mass is not None and mass.value == pytest.approx(2.0) and mass.type == 9
        report = client.push(
            [ParamEntry("MQ_MASS", 2.2, 9), ParamEntry("MQ_CTRL_MODE", 0, 6), ParamEntry("MQ_MASS", 0.0, 9)]
        )
        assert report.confirmed == ["MQ_MASS", "MQ_CTRL_MODE"]
        assert report.failed["MQ_MASS"].startswith("refused")  # 0 kg is out of range: kept 2.2
        assert runner.vehicle.get_param("MQ_MASS") == pytest.approx(2.2)
        assert runner.vehicle.get_param("MQ_CTRL_MODE") == 0
        seen: list[tuple[int, int]] = []
        pulled = client.pull(progress=lambda done, total: seen.append((done, total)))
        assert client.push([e for e in read_params(FIRMWARE_PARAMS) if e.name.startswith("MQ_")]).ok
    names = [e.name for e in pulled]
    assert names == [e.name for e in read_params(FIRMWARE_PARAMS)]
    assert dict((e.name, e.value) for e in pulled)["MQ_MASS"] == pytest.approx(2.2)
    assert seen[-1] == (len(names), len(names))
    assert runner.stats.steps > 0 and runner.server.stats.handler_errors == 0


def test_no_vehicle_is_a_timeout():
    with pytest.raises(DeviceTimeout, match="no autopilot heartbeat"):
        ParamClient.connect(f"udpin://127.0.0.1:{free_udp_port()}", timeout_s=0.5)
