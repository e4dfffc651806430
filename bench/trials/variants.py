"""The vehicles the paper compares (Fig. 8), as the bench builds them: airframe, controller, companion.

* ``morphing``: the morphing frame, the adaptive controller (``MQ_CTRL_MODE`` 1) and the adaptive
  companion (estimate, morph, push the model) - the paper's method;
* ``morphing-conventional``: the morphing frame on stock PX4 (firmware ``stock``: the allocation of
  the X geometry it was armed with, the CoG at the centre, the nominal mass and inertia; the
  hover-thrust estimator for the collective) and a companion that estimates and morphs the arms
  but pushes nothing - the paper's "morphing quadrotor with the conventional quadrotor
  controller", which is what an unmodified PX4 allows in flight;
* ``fixed``: the fixed X quadrotor (no arm servos) on stock PX4; the companion only estimates.

The stock firmware's controller is the modified firmware's conventional one (``MQ_CTRL_MODE`` 0)
until someone sets ``CA_ROTOR*``, but for the float32 rounding of those parameters (a flight's
figures agree to about 1e-8); ``tests/trials/test_stock_trial.py`` checks it.

One more, not the paper's: ``morphing-at-x``, the morphing frame whose arms stay at X (conventional
controller, an estimate-only companion) - the fixed X flown on the morphing frame's servos, a check
of the bench (it flies as ``fixed`` to the last digit).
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
    #: the firmware personality it flies (``bench.sim.vehicle.param_defs.FIRMWARES``)
    firmware: str = "modified"


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("morphing", "morphing", "adaptive", "adaptive"),
        Variant("morphing-conventional", "morphing", "conventional", "morph", "stock"),
        Variant("fixed", "fixed", "conventional", "fixed", "stock"),
        Variant("morphing-at-x", "morphing", "conventional", "estimate-only"),
    )
}
#: the three vehicles of the paper's Fig. 8
PAPER_VARIANTS = ("fixed", "morphing-conventional", "morphing")


def variant(name: str) -> Variant:
    """The variant called ``name`` (UserError naming the choices otherwise)."""
    try:
        return VARIANTS[name]
    except KeyError:
        raise UserError(f"vehicle must be one of {', '.join(VARIANTS)}, got {name!r}", field="vehicle") from None
