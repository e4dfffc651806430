"""`make test`'s scheduler (``tests/scheduling.py``) against xdist's own reading of the groups.

The group names go through pytest-xdist's ``LoadGroupScheduling`` as they do in a run (it joins
``nodeid@group`` and splits the scope off again): a name it does not read back unchanged puts
the test in a unit of the wrong kind, as parametrised flights were until 2026-12-24.
"""

from __future__ import annotations

from collections import OrderedDict
from types import SimpleNamespace
from typing import Any

import pytest
from xdist.scheduler import LoadGroupScheduling

from tests.scheduling import FLIGHT_GROUP, FlightsApart, unit_of

NODEIDS = (
    "tests/a.py::test_plain",
    "tests/a.py::test_param[1-x]",
    "tests/a.py::test_param[user@host]",
    "tests/a.py::test_param[[nested]]",
    "tests/a.py::Class::test_method[0.5]",
)


class _Node:
    """What the schedulers read of a worker: its gateway id and whether it is shutting down."""

    def __init__(self, i: int, shutting_down: bool = False) -> None:
        self.gateway = SimpleNamespace(id=f"gw{i}")
        self.shutting_down = shutting_down


@pytest.mark.parametrize("flies", [True, False])
@pytest.mark.parametrize("module_fixture", [True, False])
def test_xdist_reads_every_group_back_as_its_unit_and_kind(flies: bool, module_fixture: bool) -> None:
    sched: Any = object.__new__(LoadGroupScheduling)
    node = _Node(0)
    sched.numnodes, sched.collection = 2, None
    sched.assigned_work, sched.registered_collections = {node: {}}, {}
    units = [unit_of("tests/a.py", nodeid, flies, module_fixture) for nodeid in NODEIDS]
    sched.add_node_collection(node, list(NODEIDS), units)  # xdist joins nodeid@group here
    scopes = [sched._split_scope(joined) for joined in sched.registered_collections[node]]
    assert scopes == units
    assert all(scope.startswith(FLIGHT_GROUP) == flies for scope in scopes)
    assert len(set(scopes)) == (1 if module_fixture else len(NODEIDS))


def _scheduler(queue: list[str], nodes: list[Any]) -> Any:
    sched: Any = object.__new__(FlightsApart)
    sched.flight_workers = 3  # -n 5 on two cores: gw0-gw2 fly
    sched.workqueue = OrderedDict((scope, {}) for scope in queue)
    sched.assigned_work = {n: {} for n in nodes}
    return sched


def test_a_cpu_worker_flies_only_once_no_cpu_bound_work_is_left() -> None:
    nodes = [_Node(i) for i in range(5)]
    both = _scheduler([f"{FLIGHT_GROUP}tests/f.py", "tests/c.py"], nodes)
    assert both._next_scope(nodes[3]) == "tests/c.py"
    assert both._next_scope(nodes[0]) == f"{FLIGHT_GROUP}tests/f.py"
    flights_left = _scheduler([f"{FLIGHT_GROUP}tests/f.py"], nodes)
    assert flights_left._next_scope(nodes[3]) == f"{FLIGHT_GROUP}tests/f.py"
    cpu_left = _scheduler(["tests/c.py"], nodes)
    assert cpu_left._next_scope(nodes[0]) is None  # a flight worker never runs CPU-bound work beside them
    assert cpu_left._next_scope(nodes[4]) == "tests/c.py"


def test_work_whose_kind_has_no_live_worker_goes_to_anyone() -> None:
    nodes: list[Any] = [_Node(0), *(_Node(i, shutting_down=True) for i in range(1, 5))]
    sched = _scheduler(["tests/c.py"], nodes)
    assert sched._next_scope(nodes[0]) == "tests/c.py"
