"""How `make test` shares two cores between the real-time flights and everything else.

The flights (the simulated autopilot on the wall clock, flown through MAVSDK) spend most of their
time waiting for the clock: one uses about a third of a core. Everything else is CPU-bound. So
`pytest -n N --dist loadgroup` gives the flights workers of their own, which take nothing else,
and the CPU-bound tests the others: with ``-n 5``, three flights at a time beside two CPU-bound
workers, one per core. A CPU-bound test never runs on a flight worker, so no more than two
CPU-bound processes share the cores while a flight measures itself against real time. Once every
CPU-bound unit is handed out, the CPU workers fly what is left beside the flight workers.

Within each kind, the longest work goes first (longest-processing-time-first), from the hints
below: a 120 s module started last would leave the other workers idle at the end. A module with a
module-scoped fixture stays one unit (its fixture is set up once); the others are split per test.
"""

from __future__ import annotations

import os
from typing import Any

from xdist.scheduler import LoadGroupScheduling

#: the prefix of every group that flies in real time
FLIGHT_GROUP = "flights:"

#: units (module paths or test ids, as prefixes) known to be long, longest first: they are handed
#: out before the rest. Only an ordering hint: a unit missing here still runs, just later.
LONG_FIRST = (
    # real-time flights
    "tests/companion/test_companion_stock.py",
    "tests/trials/test_trials.py::test_morphing_hover",
    "tests/companion/test_companion_grasp.py",
    "tests/service/test_service_resources.py",
    "tests/trials/test_trials.py::test_grasp_trial",
    "tests/companion/test_companion_hover.py",
    "tests/devices/vehicle/test_vehicle_recording.py",
    "tests/trials/test_trials.py::test_a_trial_flies_an_outside_simulator",
    "tests/service/test_service_estop.py",
    "tests/test_newcomer.py",
    "tests/test_wheel.py",
    "tests/service/test_edges_estop.py::test_the_estop_and_the_status_answer_at_once",
    "tests/sim/mavlink/test_mavsdk_flight.py",
    "tests/service/test_service_flow.py",
    "tests/trials/test_one_script.py",
    "tests/service/test_operator_page.py",
    # shorter flights (10-25 s each in a `make test` of 2026-12-24), longest first
    "tests/service/test_live_jobs.py::test_a_live_job_streams",
    "tests/service/test_history_disk_full.py",
    "tests/service/test_history_files.py::test_the_listing_shows_only",
    "tests/trials/test_live_trial.py",
    "tests/trials/test_trials.py::test_a_servo_fault",
    "tests/companion/test_companion_live.py",
    "tests/service/test_history_service.py::test_after_kill_9",
    "tests/service/test_edges_browser.py::test_the_page_beyond_loopback",
    "tests/trials/test_trials.py::test_ctrl_c",
    "tests/service/test_history_service.py::test_a_second_service",
    "tests/sim/mavlink/test_mavsdk_mission.py",
    "tests/trials/test_trials.py::test_link_loss",
    # CPU-bound
    "tests/trials/test_sweep_findings.py",
    "tests/trials/test_sweep.py",
    "tests/companion/test_decision.py::test_hysteresis",
    "tests/trials/test_phases.py",
    "tests/sim/test_lockstep_cli.py",
    "tests/trials/test_mission_trial.py",
    "tests/trials/test_mismatch.py",
    "tests/trials/test_calibration_cli.py",
    "tests/telemetry/test_cli.py",
    "tests/test_bad_input.py",
    "tests/dashboards/test_replay.py",
    "tests/sim/mavlink/test_cli.py",
    "tests/sim/test_attached.py",
)


#: a group name may hold neither: xdist reads ``nodeid@group`` as a group only when the last ``@``
#: comes after the last ``]`` (``LoadGroupScheduling._split_scope``), so a parametrised test's id
#: left in its group name made it a unit of its own with no kind, handed to any worker
_NOT_IN_A_GROUP = str.maketrans({"[": "(", "]": ")", "@": "^"})


def unit_of(rel_path: str, nodeid: str, flies: bool, module_fixture: bool) -> str:
    """The xdist group of one test: a flight or not, and its module or itself."""
    unit = rel_path if module_fixture else nodeid.translate(_NOT_IN_A_GROUP)
    return f"{FLIGHT_GROUP}{unit}" if flies else unit


def _rank(scope: str) -> int:
    name = scope.removeprefix(FLIGHT_GROUP)
    return next((i for i, hint in enumerate(LONG_FIRST) if name.startswith(hint)), len(LONG_FIRST))


def _is_flight(scope: str) -> bool:
    return scope.startswith(FLIGHT_GROUP)


class FlightsApart(LoadGroupScheduling):
    """``--dist loadgroup`` with flight workers and CPU workers (see the module's docstring).

    Of ``n`` workers, one per core (at most ``n - 1``) runs the CPU-bound tests and the others,
    ``gw0`` .. ``gw{F-1}``, fly: ``-n 5`` on two cores is three flight workers and two CPU workers,
    ``-n 2`` one of each. A CPU worker with no CPU-bound work left takes flights (nothing
    CPU-bound is handed out after that); a flight worker with no flights left shuts down; work
    whose kind has no live worker left (a crashed worker's replacement) goes to anyone.
    """

    def __init__(self, config: Any, log: Any = None) -> None:
        super().__init__(config, log)
        n = config.option.numprocesses
        n = n if isinstance(n, int) and n > 1 else 2
        self.flight_workers = n - max(1, min(n - 1, os.cpu_count() or 1))

    def _flies(self, node: Any) -> bool:
        gw = str(node.gateway.id)
        return gw.startswith("gw") and gw[2:].isdigit() and int(gw[2:]) < self.flight_workers

    def _kind_alive(self, flies: bool) -> bool:
        return any(self._flies(n) == flies and not n.shutting_down for n in self.nodes)

    def _next_scope(self, node: Any) -> str | None:
        flies = self._flies(node)
        mine: list[str] = [s for s in self.workqueue if _is_flight(s) == flies]
        if not self._kind_alive(not flies):  # the other kind has no one left to run it
            mine = list(self.workqueue)
        elif not mine and not flies:
            # every CPU-bound unit is handed out: this worker flies what is left, beside at most
            # one CPU-bound test still running elsewhere, so the flights end sooner
            mine = list(self.workqueue)
        return min(mine, key=_rank, default=None)

    def _assign_work_unit(self, node: Any) -> None:
        scope = self._next_scope(node)
        if scope is None:
            node.shutdown()  # graceful: the worker finishes what it holds, then exits
            return
        work_unit = self.workqueue.pop(scope)
        self.assigned_work.setdefault(node, {})[scope] = work_unit
        collection = self.registered_collections[node]
        node.send_runtest_some([collection.index(nodeid) for nodeid, done in work_unit.items() if not done])
