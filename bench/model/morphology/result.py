"""The solvers' common result, and the validation of what a user passes in."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bench.bounds import MODEL_PAYLOAD, PayloadBounds
from bench.checks import short
from bench.errors import InvalidMorphology
from bench.model.geometry import FloatArray, neighbour_spacing_m, rotor_positions_body_m
from bench.model.metrics import MorphologyFigures, evaluate
from bench.model.vehicle import Payload, VehicleSpec


@dataclass(frozen=True, eq=False)
class MorphologyResult:
    """An optimal (or a given) morphology and how it was found; ``figures`` (metrics.evaluate)
    and, for the paper's method and given angles, ``equal_thrust_reachable`` are computed on
    first access."""

    spec: VehicleSpec
    payload: Payload
    theta_rad: FloatArray
    method: str  # "exact", "paper" or "given"
    #: exact: evaluations of the problem (batched calls, single-start stencils); paper: steps of eq (10); given: 0
    iterations: int
    #: exact: the answer is a certified strict local optimum (and the best of every one the
    #: global search found); paper: eq (10) stopped on its step tolerance
    certified: bool
    #: other morphologies equally optimal by the body's symmetry (exact only; usually empty)
    mirror_twins_rad: tuple[FloatArray, ...] = ()
    #: exact: every distinct local optimum the search certified, best first
    local_optima_rad: tuple[FloatArray, ...] = ()
    #: exact: a warm start was given and its continued answer kept
    warm_started: bool = False
    #: exact: whether equal thrusts are reachable (None: find out on first access)
    reachable: bool | None = None

    @functools.cached_property
    def figures(self) -> MorphologyFigures:
        return evaluate(self.spec, self.theta_rad, self.payload)

    @functools.cached_property
    def equal_thrust_reachable(self) -> bool:
        """Whether some feasible morphology has four equal hover thrusts for this payload."""
        if self.reachable is not None:
            return self.reachable
        from bench.model.morphology import exact  # the exact solver decides

        return exact.solve(self.spec, self.payload).reachable

    @property
    def theta_deg(self) -> FloatArray:
        out: FloatArray = np.degrees(self.theta_rad)
        return out


#: a hover thrust this far (relative to the rotor's maximum) outside [0, max] still counts as in:
#: the solvers meet their constraints to 1e-11 of the weight (local.LocalSettings.feas_tol)
THRUST_TOL_REL = 1e-9


@dataclass(frozen=True)
class ThrustViolation:
    """The rotors whose hover thrust leaves [0, max]: a morphology that cannot fly this payload."""

    rotors: tuple[int, ...]  # 1..4
    thrust_n: tuple[float, ...]  # theirs, in the same order
    max_thrust_n: float

    def __str__(self) -> str:
        need = ", ".join(f"{f:.3g}" for f in self.thrust_n)
        which = "rotor" if len(self.rotors) == 1 else "rotors"
        return (
            f"{which} {', '.join(map(str, self.rotors))} would need {need} N to hover with this payload "
            f"(allowed 0..{self.max_thrust_n:g} N)"
        )

    def brief(self) -> str:
        """A table cell: ``rotors 2, 3 < 0 N`` / ``rotor 1 > 20 N``."""
        low = [r for r, f in zip(self.rotors, self.thrust_n, strict=True) if f < 0.0]
        high = [r for r, f in zip(self.rotors, self.thrust_n, strict=True) if f >= 0.0]
        parts = [f"rotor{'s' if len(low) > 1 else ''} {', '.join(map(str, low))} < 0 N"] if low else []
        if high:
            parts.append(f"rotor{'s' if len(high) > 1 else ''} {', '.join(map(str, high))} > {self.max_thrust_n:g} N")
        return "; ".join(parts)


def thrust_violation(thrust_n: npt.ArrayLike, max_thrust_n: float) -> ThrustViolation | None:
    """The rotors of one morphology's hover thrusts (4,) outside [0, max_thrust_n], or None if all fly.

    The one feasibility test every method's answer and every report goes through.
    """
    f = np.asarray(thrust_n, dtype=float)
    tol = THRUST_TOL_REL * max_thrust_n
    bad = [i for i in range(f.size) if not -tol <= f[i] <= max_thrust_n + tol]  # NaN too
    if not bad:
        return None
    return ThrustViolation(tuple(i + 1 for i in bad), tuple(float(f[i]) for i in bad), float(max_thrust_n))


def validate_payload(payload: Payload, bounds: PayloadBounds = MODEL_PAYLOAD) -> Payload:
    """A payload with a finite mass and position inside ``bounds`` (default: what the model takes,
    :data:`bench.bounds.MODEL_PAYLOAD`), else InvalidPayload naming ``payload_mass_kg`` or ``payload_pos_body_m``."""
    m = payload.mass_kg
    mass = bounds.check_mass("payload_mass_kg", float(m) if isinstance(m, np.floating) else m)
    pos = tuple(float(v) if isinstance(v, np.floating) else v for v in payload.pos_body_m)
    x, y = bounds.check_at("payload_pos_body_m", pos)
    return Payload(mass, (x, y))


def validate_theta(spec: VehicleSpec, theta_rad: npt.ArrayLike, *, check_spacing: bool = True) -> FloatArray:
    """Arm angles (4,) or (K, 4), finite and inside the travel (and, if asked, respecting the
    rotor spacing), else InvalidMorphology."""
    t = np.asarray(theta_rad, dtype=float)
    if t.shape[-1:] != (4,) or t.ndim > 2:
        raise InvalidMorphology(f"a morphology is four arm angles, got shape {t.shape}", field="theta")
    if not np.all(np.isfinite(t)):
        i = int(np.argwhere(~np.isfinite(t))[0][-1])
        raise InvalidMorphology(
            f"arm {i + 1} angle must be finite, got {short(np.degrees(t).tolist())} deg", field="theta"
        )
    lo, hi = spec.theta_bounds_rad
    bad = np.argwhere((t < lo - 1e-9) | (t > hi + 1e-9))
    if bad.size:
        i = int(bad[0][-1])
        raise InvalidMorphology(
            f"arm {i + 1} angle {math.degrees(float(t[tuple(bad[0])])):g} deg is outside the travel "
            f"{spec.arm.theta_min_deg:g}..{spec.arm.theta_max_deg:g} deg",
            field="theta",
        )
    if check_spacing and spec.min_rotor_spacing_m is not None:
        gaps = neighbour_spacing_m(rotor_positions_body_m(t, spec.body.width_m, spec.arm.length_m)).reshape(-1, 4)
        k, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        if gaps[k, j] < spec.min_rotor_spacing_m - 1e-9:
            raise InvalidMorphology(
                f"rotors {j + 1}-{(j + 1) % 4 + 1} are {gaps[k, j]:.3f} m apart, closer than the "
                f"{spec.min_rotor_spacing_m:g} m spacing limit",
                field="theta",
            )
    out: FloatArray = np.clip(t, lo, hi)
    return out
