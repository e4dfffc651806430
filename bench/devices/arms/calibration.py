"""Arm angle <-> servo ticks, per arm, from the project folder's ``calibrations/arms.toml``.

Without that file (a project folder that has none, :mod:`bench.project`) every backend uses
:data:`REFERENCE`, the bench's reference mounting, which the simulated bus mounts its servos by;
a lab whose servos sit otherwise keeps its own file in its project folder (or names it with the
connection string's ``?calibration=FILE``). The calibration's ``source`` says which was used.

``ticks = zero_ticks + direction * theta_rad * 4096 / (2 pi)`` (4096 ticks a turn, the
XM430's Present Position unit of 0.088 deg). :meth:`ArmServoCal.travel_ticks` gives the
goal-tick range that lies inside an arm's travel, rounded inward, so a clamped goal can never
land outside the travel by rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import project
from bench.errors import CalibrationError
from bench.tomlspec import read_toml

TICKS_PER_REV = 4096
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV


@dataclass(frozen=True)
class ArmServoCal:
    """How servo ``servo_id`` drives arm ``arm`` (1..4)."""

    arm: int
    servo_id: int
    zero_ticks: int
    direction: int  # +1 or -1

    def ticks_exact(self, theta_rad: float) -> float:
        """Servo position in ticks (unrounded) for the arm angle ``theta_rad``."""
        return self.zero_ticks + self.direction * theta_rad / RAD_PER_TICK

    def theta_rad(self, ticks: float) -> float:
        """Arm angle (rad) of the servo position ``ticks``."""
        return self.direction * (ticks - self.zero_ticks) * RAD_PER_TICK

    def travel_ticks(self, theta_min_rad: float, theta_max_rad: float) -> tuple[int, int]:
        """``(lo, hi)`` goal ticks that stay inside ``[theta_min, theta_max]``, rounded inward."""
        a, b = sorted((self.ticks_exact(theta_min_rad), self.ticks_exact(theta_max_rad)))
        return math.ceil(a - 1e-9), math.floor(b + 1e-9)


@dataclass(frozen=True)
class ArmsCalibration:
    """The four arms' servo calibrations, arm 1 first."""

    arms: tuple[ArmServoCal, ArmServoCal, ArmServoCal, ArmServoCal]
    source: str = "built-in"

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """Dynamixel IDs of arms 1..4."""
        return tuple(a.servo_id for a in self.arms)

    def for_servo(self, servo_id: int) -> ArmServoCal:
        """The calibration of the arm that servo ``servo_id`` drives (KeyError if none)."""
        for cal in self.arms:
            if cal.servo_id == servo_id:
                return cal
        raise KeyError(servo_id)

    def as_dict(self) -> dict[str, Any]:
        """A flat dict for recording metadata."""
        out: dict[str, Any] = {"source": self.source, "ticks_per_rev": TICKS_PER_REV}
        for a in self.arms:
            out[f"arm{a.arm}"] = {"servo_id": a.servo_id, "zero_ticks": a.zero_ticks, "direction": a.direction}
        return out


#: the bench's reference mounting (as the repository's ``calibrations/arms.toml`` holds it): servo
#: ids 1..4 on arms 1..4, every servo the same way up, zero at 1024 / 2048 ticks alternately
REFERENCE = ArmsCalibration(
    arms=(
        ArmServoCal(arm=1, servo_id=1, zero_ticks=1024, direction=1),
        ArmServoCal(arm=2, servo_id=2, zero_ticks=2048, direction=1),
        ArmServoCal(arm=3, servo_id=3, zero_ticks=1024, direction=1),
        ArmServoCal(arm=4, servo_id=4, zero_ticks=2048, direction=1),
    ),
    source="built-in reference",
)


def parse_calibration(doc: dict[str, Any], source: str = "<dict>") -> ArmsCalibration:
    """Validate a parsed ``arms.toml`` document; errors name the field."""

    def fail(field: str, why: str) -> CalibrationError:
        return CalibrationError(f"{source}: {field}: {why}", field=field)

    ticks = doc.get("ticks_per_rev", TICKS_PER_REV)
    if ticks != TICKS_PER_REV:
        raise fail("ticks_per_rev", f"the XM430 has {TICKS_PER_REV} ticks a turn, got {ticks!r}")
    arms = doc.get("arm")
    if not isinstance(arms, list) or len(arms) != 4:
        raise fail("arm", f"need four [[arm]] tables (arms 1..4), got {0 if not isinstance(arms, list) else len(arms)}")
    out = []
    for i, table in enumerate(arms, start=1):
        if not isinstance(table, dict):
            raise fail(f"arm[{i}]", "must be a table")
        values = {}
        for key in ("servo_id", "zero_ticks", "direction"):
            value = table.get(key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise fail(f"arm[{i}].{key}", f"must be an integer, got {value!r}")
            values[key] = value
        if not 0 <= values["servo_id"] <= 252:
            raise fail(f"arm[{i}].servo_id", f"must be a Dynamixel id 0..252, got {values['servo_id']}")
        if values["direction"] not in (1, -1):
            raise fail(f"arm[{i}].direction", f"must be +1 or -1, got {values['direction']}")
        cal = ArmServoCal(arm=i, **values)
        lo, hi = sorted((cal.ticks_exact(0.0), cal.ticks_exact(math.pi / 2)))
        if lo < 0 or hi > TICKS_PER_REV - 1:
            raise fail(
                f"arm[{i}].zero_ticks",
                f"the travel 0..90 deg maps to ticks {lo:.0f}..{hi:.0f}, outside 0..{TICKS_PER_REV - 1}",
            )
        out.append(cal)
    ids = [c.servo_id for c in out]
    if len(set(ids)) != 4:
        raise fail("arm.servo_id", f"servo ids must differ, got {ids}")
    return ArmsCalibration(arms=tuple(out), source=source)  # type: ignore[arg-type]


#: the ``calibration=`` value that names :data:`REFERENCE` (the simulated bus's own mounting)
REFERENCE_NAME = "reference"


def load_calibration(path: str | Path | None = None, *, required: bool = False) -> ArmsCalibration:
    """Load ``path`` (``reference``: :data:`REFERENCE`), else the project folder's
    ``calibrations/arms.toml``; where the project folder has none, :data:`REFERENCE`, or with
    ``required`` (real servos: wrong offsets would put the travel limits in the wrong place) a
    ``CalibrationError`` saying what to give. ``CalibrationError`` naming the field if a file is bad."""
    if path is not None and str(path) == REFERENCE_NAME:
        return REFERENCE
    if path is None:
        where = project.current()
        p = where.arms_calibration
        if not p.exists():
            if required:
                raise CalibrationError(
                    f"no arm calibration: {p} is missing ({where.where}); give ?calibration=FILE, "
                    f"or calibration={REFERENCE_NAME} for the bench's reference mounting",
                    field="calibration",
                )
            return REFERENCE
    else:
        p = Path(path)
    doc, _text = read_toml(p, "the arms calibration", CalibrationError)
    return parse_calibration(doc, source=str(p))
