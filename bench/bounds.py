"""The one table of payload bounds: every layer that checks a payload checks it here.

Two rows, each for a reason:

* :data:`FLIGHT_PAYLOAD` is what the bench flies and plans for: trial specs, the simulator
  (``bench sim``, ``sim://``), the sweep grid, the service's requests and ``bench morphology``.
  3 kg keeps a 2 kg vehicle's hover thrust (5 kg, 12 N a rotor) well inside the rotors' 20 N, so the
  controller keeps headroom to manoeuvre; 0.3 m from the body centre is past where any morphology
  carries 1 kg (the paper flies 1 kg at 0-20 cm).
* :data:`MODEL_PAYLOAD` is what the model's pure functions (:mod:`bench.model`) accept from code:
  past anything a morphology carries (6.15 kg at the centre), so the solver can be tested at the
  edge where equal thrust becomes unreachable, yet small enough that a typo (1e6 kg) is refused
  before it overflows the figures.

A payload is checked by :meth:`PayloadBounds.check` (mass, position), which raises the caller's
:class:`~bench.errors.UserError` kind naming the caller's own spelling of the field
(``--payload-mass``, ``payload.mass_kg``, ``payload_mass``), so the message names what the user typed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bench.checks import check_number, short
from bench.errors import InvalidPayload, UserError


@dataclass(frozen=True)
class PayloadBounds:
    """A payload's mass range (kg) and its largest |x|, |y| from the body centre (m, body frame)."""

    mass_min_kg: float
    mass_max_kg: float
    offset_max_m: float

    def check_mass(self, name: str, value: Any, *, error: type[UserError] = InvalidPayload) -> float:
        """``value`` as a mass in kg within the bounds, else ``error`` naming ``name``."""
        return check_number(name, value, ge=self.mass_min_kg, le=self.mass_max_kg, unit="kg", error=error)

    def check_at(self, name: str, value: Any, *, error: type[UserError] = InvalidPayload) -> tuple[float, float]:
        """``value`` as body (x, y) in m, each within +-``offset_max_m``, else ``error`` naming ``name``."""
        if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 2:
            raise error(f"{name}: must be [x, y] in m (body frame), got {short(value)}", field=name)
        lim = self.offset_max_m
        x, y = (check_number(f"{name}[{i}]", v, ge=-lim, le=lim, unit="m", error=error) for i, v in enumerate(value))
        return x, y


#: what the bench flies and plans for (see the module docstring)
FLIGHT_PAYLOAD = PayloadBounds(mass_min_kg=0.0, mass_max_kg=3.0, offset_max_m=0.3)
#: what the model's pure functions accept from code (see the module docstring)
MODEL_PAYLOAD = PayloadBounds(mass_min_kg=0.0, mass_max_kg=100.0, offset_max_m=10.0)
