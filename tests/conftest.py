"""Test-wide settings: hypothesis runs derandomised (the same examples on every machine, so CI
does not pass or fail by luck); ``BENCH_SOAK=1`` switches to fresh random examples."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("soak", derandomize=False, print_blob=True)
settings.load_profile("soak" if os.environ.get("BENCH_SOAK") == "1" else "ci")


#: the modules that fly in real time (the simulated autopilot on the wall clock, through MAVSDK):
#: `make test` runs them one after the other on one worker, so two flights never share the cores
#: (their figures are measured against real time), while the other worker runs everything else
REAL_TIME_FLIGHTS = (
    "tests/trials/test_trials.py",
    "tests/trials/test_one_script.py",
    "tests/companion/test_companion_grasp.py",
    "tests/companion/test_companion_hover.py",
    "tests/companion/test_companion_stock.py",
    "tests/companion/test_companion_cli.py",
    "tests/sim/mavlink/test_mavsdk_flight.py",
    "tests/sim/mavlink/test_mavsdk_mission.py",
    "tests/devices/vehicle/",
    "tests/service/",
    "tests/test_wheel.py",
)


def pytest_collection_modifyitems(config, items) -> None:  # type: ignore[no-untyped-def]
    """With pytest-xdist's ``--dist loadgroup``: the real-time flights in one group, every other module
    in a group of its own (its module-scoped fixtures are then set up once, on one worker)."""
    import pytest

    root = config.rootpath
    for item in items:
        rel = item.path.relative_to(root).as_posix()
        group = "flights" if any(rel.startswith(p) for p in REAL_TIME_FLIGHTS) else rel
        item.add_marker(pytest.mark.xdist_group(group))
