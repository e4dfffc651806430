"""Faults the simulated stand injects: what each is (:class:`SimFault`) and when it is active.

Kinds: ``noise_burst`` (noise multiplied by ``magnitude``), ``stuck`` (a reading frozen),
``overcurrent`` (``magnitude`` extra amps), ``corrupt`` / ``drop`` / ``garbage`` (each line hit
with probability ``magnitude``), ``hang`` (the firmware stops talking), ``unplug`` (the cable is
pulled: the pty closes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bench.checks import check_number
from bench.devices.stand.base import THROTTLE_MAX_US, THROTTLE_MIN_US

#: kinds whose magnitude is a probability per line, and the largest magnitude of the others
PROBABILITY_KINDS = ("corrupt", "drop", "garbage")
MAX_MAGNITUDE = {"noise_burst": 1000.0, "overcurrent": 1000.0}  # a noise multiplier; amps
#: the latest a fault may start, and the longest it may last, stand time (a day)
MAX_FAULT_TIME_S = 86400.0
FAULT_KINDS = ("noise_burst", "stuck", "overcurrent", "corrupt", "drop", "garbage", "hang", "unplug")
#: the readings of a sample, by name (a ``stuck`` fault freezes one)
READINGS = ("thrust_n", "torque_n_m", "voltage_v", "current_a", "rpm", "motor_temp_c")


@dataclass(frozen=True)
class SimFault:
    """A fault the sim injects, active from ``at_s`` (stand time) or from the first time the ESC
    output reaches ``at_throttle_us``, for ``duration_s``.

    ``magnitude``: noise_burst: noise multiplier; overcurrent: extra amps; corrupt / drop /
    garbage: probability per line. ``channel``: the reading a ``stuck`` fault freezes.
    """

    kind: str
    at_s: float = 0.0
    at_throttle_us: float | None = None
    duration_s: float = math.inf
    magnitude: float = 0.0
    channel: str = "thrust_n"

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault kind {self.kind!r}: expected one of {', '.join(FAULT_KINDS)}")
        if self.kind == "stuck" and self.channel not in READINGS:
            raise ValueError(f"stuck fault channel {self.channel!r}: expected one of {', '.join(READINGS)}")
        check_number("fault_at_s", self.at_s, ge=0.0, le=MAX_FAULT_TIME_S, unit="s")
        if self.at_throttle_us is not None:
            check_number("fault_at_throttle_us", self.at_throttle_us, ge=THROTTLE_MIN_US, le=THROTTLE_MAX_US, unit="us")
        if not math.isinf(self.duration_s):  # inf: for ever (the default)
            check_number("fault_duration_s", self.duration_s, gt=0.0, le=MAX_FAULT_TIME_S, unit="s")
        top = 1.0 if self.kind in PROBABILITY_KINDS else MAX_MAGNITUDE.get(self.kind, math.inf)
        check_number("fault_magnitude", self.magnitude, ge=0.0, le=top if math.isfinite(top) else None)


@dataclass
class FaultState:
    """One injected fault: when it started, and the value a ``stuck`` fault holds."""

    fault: SimFault
    start_s: float | None = None
    frozen: float | None = None

    def active(self, t_s: float, throttle_us: float) -> bool:
        f = self.fault
        if self.start_s is None:
            if f.at_throttle_us is None:
                if t_s >= f.at_s:
                    self.start_s = f.at_s
            elif throttle_us >= f.at_throttle_us and t_s >= f.at_s:
                self.start_s = t_s
        return self.start_s is not None and self.start_s <= t_s < self.start_s + f.duration_s
