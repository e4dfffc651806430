"""The stand firmware's tests: the image ``make firmware`` built, on the emulated board.

The session fixture builds with ``make -C firmware/stand`` (quick, and a no-op when up to date)
and points ``$BENCH_STAND_FIRMWARE`` at the build, so every test runs the image one would
flash. Without avr-gcc the tests skip saying so -- unless ``BENCH_REQUIRE_FIRMWARE=1`` (set by
``make test``, which installs the toolchain first): then a missing toolchain fails.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.sim.stand.avr import FIRMWARE_ENV, FirmwareBuild, firmware_build

REPO = Path(__file__).resolve().parents[2]
FIRMWARE_DIR = REPO / "firmware" / "stand"


@pytest.fixture(scope="session")
def built_firmware() -> Iterator[FirmwareBuild]:
    required = os.environ.get("BENCH_REQUIRE_FIRMWARE") == "1"
    if shutil.which("avr-gcc") is None or shutil.which("simavr") is None:
        if required:
            pytest.fail("avr-gcc / simavr missing although BENCH_REQUIRE_FIRMWARE=1: run `make firmware`")
        pytest.skip("avr-gcc or simavr not installed: `make firmware` installs them and builds the image")
    done = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(FIRMWARE_ENV, str(FIRMWARE_DIR / "build"))
        yield firmware_build()
