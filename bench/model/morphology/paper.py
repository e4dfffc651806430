"""The paper's optimiser, eq (10), as printed: gradient ascent on eta with C's gradient projected
off eta's.

    theta_{k+1} = theta_k + beta_1 grad eta + beta_2 (grad C - proj_{grad eta} grad C)        # eq (10)
    proj_{grad eta} grad C = (grad C . grad eta / |grad eta|^2) grad eta

with eta in N/W (eq 7) and C in (rad/s^2)/N (eq 9), started at the X configuration and stopped
when a step moves no arm by more than ``tol_deg`` (or after ``max_iter`` steps). The C term is
orthogonal to grad eta, so to first order it moves along the level set of eta: efficiency
first, controllability in what it leaves free. The gradients are central differences (one
batched evaluation of the eight neighbours a step); C is a max over rotors, so at its kinks the
difference quotient is the mean of the one-sided slopes, as a numerical gradient of the text's
formula would be.

The box and the spacing (docs/model.md): each step is clipped to the travel, then every pair of
neighbouring rotors closer than the spacing limit is pushed apart along the gradient of its
distance in its two angles (clipped to the travel again), the four pairs swept until all hold.
The spacing set is not convex in theta, so this is a first-order projection.

Gains (tuned on the paper's grid, docs/model.md): beta_1 = 400 rad per (N/W per rad) and
beta_2 = 4e-5 rad per ((rad/s^2)/N per rad), the pair of a grid search that stops in the fewest
steps while stopping on the tolerance in all 15 cases (larger gains start to chatter across the
equal-thrust set, where grad eta changes direction abruptly, and never stop). The tolerance,
0.01 deg, is a ninth of the servo's 0.088 deg tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.model.geometry import X_CONFIG_RAD, FloatArray, pivot_positions_body_m, rotor_positions_body_m
from bench.model.metrics import evaluate
from bench.model.morphology.derivatives import derivatives
from bench.model.vehicle import Payload, VehicleSpec


@dataclass(frozen=True)
class PaperSettings:
    """Gains and stopping rule of eq (10)."""

    beta1: float = 400.0  # rad per (N/W per rad) of grad eta, beta_1 of eq (10)
    beta2: float = 4e-5  # rad per ((rad/s^2)/N per rad) of grad C, beta_2 of eq (10)
    max_iter: int = 2000
    tol_deg: float = 0.01
    fd_step_rad: float = 1e-5
    repair_sweeps: int = 20


@dataclass(frozen=True)
class PaperOutcome:
    theta_rad: FloatArray
    iterations: int
    converged: bool


def project(spec: VehicleSpec, theta: FloatArray, sweeps: int) -> FloatArray:
    """Clip to the travel, then push apart neighbouring rotors closer than the spacing limit."""
    lo, hi = spec.theta_bounds_rad
    t = np.clip(theta, lo, hi)
    d_min = spec.min_rotor_spacing_m
    if d_min is None:
        return t
    d, l = spec.body.width_m, spec.arm.length_m
    pivots = pivot_positions_body_m(d)
    for _ in range(sweeps):
        moved = False
        for i in range(4):
            j = (i + 1) % 4
            r = rotor_positions_body_m(t, d, l)
            gap = r[j, :2] - r[i, :2]
            dist = math.hypot(gap[0], gap[1])
            if dist >= d_min - 1e-12:
                continue
            # d r_i / d theta_i = l (-u_iy, u_ix): the arm's tip moves at right angles to it
            ui, uj = (r[i, :2] - pivots[i, :2]) / l, (r[j, :2] - pivots[j, :2]) / l
            gi = -float(gap @ (l * np.array([-ui[1], ui[0]]))) / dist
            gj = float(gap @ (l * np.array([-uj[1], uj[0]]))) / dist
            g2 = gi * gi + gj * gj
            if g2 < 1e-18:
                continue
            step = (d_min - dist) / g2 * 1.000001
            t[i] = min(max(t[i] + step * gi, lo), hi)
            t[j] = min(max(t[j] + step * gj, lo), hi)
            moved = True
        if not moved:
            break
    return t


def solve(
    spec: VehicleSpec, payload: Payload, settings: PaperSettings | None = None, start_rad: FloatArray | None = None
) -> PaperOutcome:
    """Run eq (10) from the X configuration, or from ``start_rad``: its previous answer, as the paper
    runs it in flight (time step k to k + 1 for each new estimate, ``max_iter`` steps at most)."""
    st = settings or PaperSettings()
    start = X_CONFIG_RAD if start_rad is None else np.asarray(start_rad, dtype=float)
    theta = project(spec, start.copy(), st.repair_sweeps)
    tol = math.radians(st.tol_deg)

    def figures(x: FloatArray) -> FloatArray:
        fig = evaluate(spec, x, payload)
        return np.stack([np.asarray(fig.efficiency), np.asarray(fig.controllability)], axis=-1)

    for k in range(1, st.max_iter + 1):
        grad = derivatives(figures, theta[None], st.fd_step_rad, hessian=False).grad[0]
        g_eta, g_c = grad[0], grad[1]
        n2 = float(g_eta @ g_eta)
        along = float(g_c @ g_eta) / n2 * g_eta if n2 > 0.0 else 0.0 * g_eta
        nxt = project(spec, theta + st.beta1 * g_eta + st.beta2 * (g_c - along), st.repair_sweeps)  # eq (10)
        step = float(np.max(np.abs(nxt - theta)))
        theta = nxt
        if step < tol:
            return PaperOutcome(theta, k, True)
    return PaperOutcome(theta, st.max_iter, False)
