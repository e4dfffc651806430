"""The vehicles the paper compares, as the bench builds them: airframe, controller and companion mode.

* ``morphing``: the morphing frame, the adaptive controller (``MQ_CTRL_MODE`` 1) and the adaptive
  companion (estimate, morph, push) - the paper's method;
* ``morphing-conventional``: the morphing frame with the conventional controller (``MQ_CTRL_MODE``
  0) and an estimate-only companion (it records its estimates and moves nothing: the arms stay at X);
* ``fixed``: the fixed X quadrotor (no arm servos) with the conventional controller; the companion
  only estimates.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.companion.decision import Mode
from bench.errors import UserError
from bench.sim.build import Airframe, Controller


@dataclass(frozen=True)
class Variant:
    name: str
    airframe: Airframe
    controller: Controller
    companion: Mode


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("morphing", "morphing", "adaptive", "adaptive"),
        Variant("morphing-conventional", "morphing", "conventional", "estimate-only"),
        Variant("fixed", "fixed", "conventional", "fixed"),
    )
}


def variant(name: str) -> Variant:
    """The variant called ``name`` (UserError naming the choices otherwise)."""
    try:
        return VARIANTS[name]
    except KeyError:
        raise UserError(f"vehicle must be one of {', '.join(VARIANTS)}, got {name!r}", field="vehicle") from None
