"""How `make test` shares two cores between the real-time flights and everything else.

The flights (the simulated autopilot on the wall clock, flown through MAVSDK) spend most of their
time waiting for the clock: one uses about a third of a core. Everything else is CPU-bound. So
`pytest -n N --dist loadgroup` gives the flights workers of their own, which take nothing else,
and the CPU-bound tests the others: with ``-n 5``, three flights at a time beside two CPU-bound
workers, one per core. A CPU-bound test never runs on a flight worker, so no more than two
CPU-bound processes share the cores while a flight measures itself against real time.

Within each kind, the longest work goes first (longest-processing-time-first), from the hints
below: a 120 s module started last would leave the other workers idle at the end. A module with a
module-scoped fixture stays one unit (its fixture is set up once); the others are split per test.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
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
    "tests/sim/mavlink/test_mavsdk_flight.py",
    "tests/service/test_service_flow.py",
    "tests/trials/test_one_script.py",
    "tests/service/test_operator_page.py",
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


def unit_of(rel_path: str, nodeid: str, flies: bool, module_fixture: bool) -> str:
    """The xdist group of one test: a flight or not, and its module or itself."""
    unit = rel_path if module_fixture else nodeid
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
    ``-n 2`` one of each. A worker with nothing of its kind left shuts down; work whose kind
    has no live worker left (a crashed worker's replacement) goes to anyone.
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
        mine: Iterable[str] = (s for s in self.workqueue if _is_flight(s) == flies)
        if not self._kind_alive(not flies):  # the other kind has no one left to run it
            mine = iter(self.workqueue)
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
