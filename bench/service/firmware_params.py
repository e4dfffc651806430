"""Firmware parameters through the service: the same client and file functions ``bench params`` uses.

On the ``sim`` backend the vehicle is a simulated autopilot started for the request, with its
parameter memory in ``DATA/sim-vehicle.params`` (what a push left; the next simulated trial flies
with it); on ``hw`` it is the vehicle at ``--vehicle``. Each request holds the vehicle while it
works (:meth:`~bench.service.jobs.JobManager.reserve`: checked free and taken in one step, so no
trial starts during a push and no two pushes mix); a pulled file never takes an existing name.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
from collections.abc import Iterator
from typing import Any

from bench.devices.uri import free_udp_port
from bench.devices.vehicle.param_client import ParamClient
from bench.devices.vehicle.params_file import DiffKind, diff_params, read_params, write_params
from bench.errors import ParamError
from bench.service.devices import Devices
from bench.service.history import unused
from bench.service.jobs import JobManager
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS

TIMEOUT_S = 10.0


@contextlib.contextmanager
def _client(devices: Devices) -> Iterator[ParamClient]:
    url = devices.params_url()
    if url is not None:
        with ParamClient.connect(url, timeout_s=TIMEOUT_S) as client:
            yield client
        return
    from bench.sim.build import build_sim, sim_spec

    port = free_udp_port()
    memory = devices.sim_params if devices.sim_params.is_file() else None
    sitl = build_sim(sim_spec(links=(f"udpin://127.0.0.1:{port}",), noise=False, params=memory)).sitl
    assert sitl is not None  # it has a link
    with sitl, ParamClient.connect(f"udpout://127.0.0.1:{port}", timeout_s=TIMEOUT_S) as client:
        yield client


def diff(devices: Devices, jobs: JobManager) -> dict[str, Any]:
    reference = read_params(FIRMWARE_PARAMS)
    with jobs.reserve("vehicle", "a parameter diff"), _client(devices) as client:
        pulled = client.pull()
    diffs = [d for d in diff_params(reference, pulled) if d.kind is not DiffKind.EXTRA]
    return {
        "reference": FIRMWARE_PARAMS.name,
        "differences": [
            {
                "name": d.name,
                "kind": d.kind.value,
                "reference": d.reference.formatted_value() if d.reference else None,
                "vehicle": d.other.formatted_value() if d.other else None,
            }
            for d in diffs
        ],
        "same": len(reference) - len(diffs),
    }


def push(devices: Devices, jobs: JobManager) -> dict[str, Any]:
    entries = read_params(FIRMWARE_PARAMS)
    with jobs.reserve("vehicle", "a parameter push"), _client(devices) as client:
        if client.armed:
            raise ParamError("the vehicle is armed: land first", field="device")
        report = client.push(entries)
        if devices.params_url() is None:  # the simulated vehicle's memory keeps what was pushed
            devices.sim_params.parent.mkdir(parents=True, exist_ok=True)
            write_params(devices.sim_params, client.pull(), comment=("the simulated vehicle's parameters",))
    return {"confirmed": len(report.confirmed), "failed": dict(report.failed)}


def pull(devices: Devices, jobs: JobManager) -> dict[str, Any]:
    with jobs.reserve("vehicle", "a parameter pull"):
        with _client(devices) as client:
            entries = client.pull()
        folder = devices.config.data / "params"
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParamError(f"{folder}: cannot make the folder ({exc.strerror or exc})", field="output") from None
        # to the millisecond, and never over a file that is there (pulls hold the vehicle: one at a time)
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%S.%f")[:-3] + "Z"
        path = unused(folder / f"pulled-{stamp}.params")
        write_params(path, entries, comment=("pulled by the bench service",))
    return {"file": path.name, "count": len(entries)}
