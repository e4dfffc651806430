"""``optimal_morphology``: the one entry point to the solvers; ``evaluate_morphology`` for given angles."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from bench.errors import InfeasiblePayload, InfeasibleResult, UserError
from bench.model.morphology import exact, paper
from bench.model.morphology.result import MorphologyResult, thrust_violation, validate_payload, validate_theta
from bench.model.vehicle import Payload, VehicleSpec

METHODS = ("exact", "paper")


def optimal_morphology(
    spec: VehicleSpec,
    payload: Payload,
    *,
    method: str = "exact",
    warm_start: npt.ArrayLike | None = None,
    **options: Any,
) -> MorphologyResult:
    """The optimal morphology for ``payload``: maximise eta (eq 7), then C (eq 9).

    ``method="exact"`` (default) is the exact lexicographic solver (``exact.ExactSettings``
    fields as options); ``"paper"`` is eq (10) as printed (``paper.PaperSettings`` fields:
    beta1, beta2, max_iter, tol_deg, ...). ``warm_start`` (rad): for the exact solver previous
    answers, (4,) or (K, 4), to continue first; for eq (10) the one previous answer (4,) to take its
    steps from (the paper's iteration in time), else it starts at the X configuration. Raises
    InvalidPayload, InvalidMorphology (a bad warm start), InfeasiblePayload (no morphology carries
    it) or InfeasibleResult (the method's answer cannot fly although another morphology could).
    """
    payload = validate_payload(payload)
    return _flies(_solve(spec, payload, method, warm_start, options))


def _solve(
    spec: VehicleSpec, payload: Payload, method: str, warm_start: npt.ArrayLike | None, options: dict[str, Any]
) -> MorphologyResult:
    if method == "exact":
        warm = None if warm_start is None else validate_theta(spec, warm_start, check_spacing=False)
        out = exact.solve(spec, payload, warm, exact.ExactSettings(**options))
        return MorphologyResult(
            spec,
            payload,
            out.theta_rad,
            "exact",
            out.evaluations,
            out.certified,
            out.twins_rad,
            out.optima_rad,
            out.warm,
            out.reachable,
        )
    if method == "paper":
        start = None
        if warm_start is not None:
            start = validate_theta(spec, warm_start, check_spacing=False)
            if start.shape != (4,):
                raise UserError(f"eq (10) continues from one previous answer (four angles), got shape {start.shape}")
        settings = paper.PaperSettings(**options)
        exact.check_total_thrust(spec, payload)
        out_p = paper.solve(spec, payload, settings, start)
        return MorphologyResult(spec, payload, out_p.theta_rad, "paper", out_p.iterations, out_p.converged)
    raise UserError(f"unknown morphology method {method!r}: choose one of {', '.join(METHODS)}")


def _flies(result: MorphologyResult) -> MorphologyResult:
    """``result`` if every hover thrust at it lies in [0, max_thrust]; otherwise no result at all.

    Every method's answer passes here. One that needs a negative or over-limit thrust is
    refused: InfeasiblePayload when no morphology carries the payload (the exact solver decides),
    else InfeasibleResult (the method fell short of a feasible answer that exists).
    """
    violation = thrust_violation(result.figures.thrust_n, result.spec.rotor.max_thrust_n)
    if violation is None:
        return result
    where = f"at theta = {np.round(result.theta_deg, 2).tolist()} deg {violation}"
    if result.method == "given":
        raise InfeasiblePayload(where)
    if result.method != "exact":
        exact.solve(result.spec, result.payload)  # InfeasiblePayload if no morphology carries it
    raise InfeasibleResult(
        f"the {result.method} method's answer cannot fly: {where}; a feasible morphology exists (--method exact)"
    )


def evaluate_morphology(spec: VehicleSpec, theta_rad: npt.ArrayLike, payload: Payload) -> MorphologyResult:
    """Figures of a given morphology (InvalidMorphology outside the travel or the spacing;
    InfeasiblePayload when a hover thrust at it leaves [0, max_thrust])."""
    payload = validate_payload(payload)
    theta = validate_theta(spec, theta_rad)
    if theta.shape != (4,):
        raise UserError(f"evaluate one morphology (four angles) at a time, got shape {theta.shape}")
    return _flies(MorphologyResult(spec, payload, theta, "given", 0, True))
