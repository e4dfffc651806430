"""Test-wide settings: hypothesis runs derandomised (the same examples on every machine, so CI
does not pass or fail by luck); ``BENCH_SOAK=1`` switches to fresh random examples."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("soak", derandomize=False, print_blob=True)
settings.load_profile("soak" if os.environ.get("BENCH_SOAK") == "1" else "ci")


#: the modules that fly in real time (the simulated autopilot on the wall clock, through MAVSDK):
#: under `make test` they run on flight workers of their own, never beside more CPU-bound tests than
#: there are cores (their figures are measured against real time; ``tests/scheduling.py``)
REAL_TIME_FLIGHTS = (
    "tests/trials/test_trials.py",
    "tests/trials/test_one_script.py",
    "tests/trials/test_live_trial.py",
    "tests/companion/test_companion_grasp.py",
    "tests/companion/test_companion_hover.py",
    "tests/companion/test_companion_stock.py",
    "tests/companion/test_companion_cli.py",
    "tests/companion/test_companion_live.py",
    "tests/sim/mavlink/test_mavsdk_flight.py",
    "tests/sim/mavlink/test_mavsdk_mission.py",
    "tests/devices/vehicle/",
    "tests/service/",
    "tests/test_wheel.py",
    "tests/test_newcomer.py",
)


def pytest_collection_modifyitems(config, items) -> None:  # type: ignore[no-untyped-def]
    """With pytest-xdist's ``--dist loadgroup``: each test in the group of its kind (a real-time
    flight or not) and unit (its module, when a module-scoped fixture is set up once for it, or
    else the test alone)."""
    import pytest

    from tests.scheduling import unit_of

    root = config.rootpath
    for item in items:
        rel = item.path.relative_to(root).as_posix()
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        wide = any(d.scope in ("module", "package") for fds in defs.values() for d in fds)
        flies = any(rel.startswith(p) for p in REAL_TIME_FLIGHTS)
        item.add_marker(pytest.mark.xdist_group(unit_of(rel, item.nodeid, flies, wide)))


def pytest_xdist_make_scheduler(config, log):  # type: ignore[no-untyped-def]
    """`make test`'s scheduler: the flights on workers of their own (``tests/scheduling.py``)."""
    if config.getoption("dist") != "loadgroup":
        return None
    from tests.scheduling import FlightsApart

    return FlightsApart(config, log)
