"""An independent brute-force reference for the optimal morphology, for the tests only.

It shares nothing with ``bench.model.morphology`` but ``bench.model.metrics.evaluate`` (the
figures): its own dense grid over the whole 4-D box of arm angles, its own constraints, and
SciPy's SLSQP as the local polish. Lexicographic as the definition in docs/model.md:

1. every grid point (``step_deg`` apart, all four angles) is evaluated; the feasible ones keep
   every hover thrust in [0, max] and the neighbouring rotors at least the spacing apart;
2. least power (= most efficient, eq 7): SLSQP from the best ``starts`` feasible grid points
   that are grid-local minima, then from the best points overall;
   (with no feasible grid point, from the least infeasible ones);
3. if the least power is that of four equal thrusts, the most controllable (eq 9) morphology
   with f1 = f3 and f2 = f4 (with the yaw balance: all four equal), by SLSQP from the grid
   points closest to equal thrust with the best C; otherwise the most controllable one within
   the 1e-9 efficiency tie band of the least power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.model.metrics import evaluate
from bench.model.vehicle import Payload, VehicleSpec

TIE = 1e-9  # the efficiency tie band of "maximises eta"


@dataclass(frozen=True)
class Reference:
    theta_rad: np.ndarray
    power_w: float
    controllability: float
    equal_thrust: bool


class _Model:
    """Figures and central-difference Jacobians of the columns used by the polish."""

    def __init__(self, spec: VehicleSpec, payload: Payload) -> None:
        self.spec, self.payload = spec, payload
        self.weight = (spec.total_mass_kg + payload.mass_kg) * spec.gravity_m_s2
        self.h = 1e-6
        self.offs = np.vstack([np.zeros(4), np.eye(4) * self.h, -np.eye(4) * self.h])
        self.cache: dict[bytes, dict[str, tuple[np.ndarray, np.ndarray]]] = {}

    def columns(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        fig = evaluate(self.spec, theta, self.payload)
        f = fig.thrust_n / self.spec.rotor.max_thrust_n
        cons = [f, 1.0 - f]
        if self.spec.min_rotor_spacing_m is not None:
            cons.append(fig.spacing_m / self.spec.min_rotor_spacing_m - 1.0)
        return {
            "power": np.atleast_1d(fig.power_w)[..., None],
            "rows": fig.sensitivity_n_s2_per_rad,
            "cons": np.concatenate(cons, axis=-1),
            "equal": np.stack(
                [fig.thrust_n[..., 0] - fig.thrust_n[..., 2], fig.thrust_n[..., 1] - fig.thrust_n[..., 3]], -1
            )
            / self.weight,
        }

    def at(self, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        key = x.tobytes()
        if key not in self.cache:
            if len(self.cache) > 32:
                self.cache.clear()
            cols = self.columns(x[None] + self.offs)
            self.cache[key] = {k: (v[0], (v[1:5] - v[5:9]).T / (2 * self.h)) for k, v in cols.items()}
        return self.cache[key]


def _slsqp(model: _Model, x0: np.ndarray, stage: str, p_ref: float, cap: float | None) -> np.ndarray:
    from scipy.optimize import minimize  # here: scipy is a second of every worker's collection

    lo, hi = model.spec.theta_bounds_rad
    bounds = [(lo, hi)] * 4
    cons = [
        {
            "type": "ineq",
            "fun": lambda x: model.at(x[:4])["cons"][0],
            "jac": lambda x: _pad(model.at(x[:4])["cons"][1], x),
        }
    ]
    if stage == "power":
        res = minimize(
            lambda x: model.at(x)["power"][0][0] / p_ref,
            x0,
            jac=lambda x: model.at(x)["power"][1][0] / p_ref,
            method="SLSQP",
            bounds=bounds,
            constraints=cons,
            options={"ftol": 1e-14, "maxiter": 300},
        )
        return np.clip(res.x, lo, hi)
    r0 = float(model.at(x0)["rows"][0].max())
    cons.append(
        {
            "type": "ineq",
            "fun": lambda z: z[4] - model.at(z[:4])["rows"][0] / r0,
            "jac": lambda z: np.hstack([-model.at(z[:4])["rows"][1] / r0, np.ones((4, 1))]),
        }
    )
    if cap is None:
        cons.append(
            {
                "type": "eq",
                "fun": lambda z: model.at(z[:4])["equal"][0],
                "jac": lambda z: _pad(model.at(z[:4])["equal"][1], z),
            }
        )
    else:
        cons.append(
            {
                "type": "ineq",
                "fun": lambda z: np.atleast_1d(1.0 - model.at(z[:4])["power"][0][0] / cap) / TIE,
                "jac": lambda z: _pad(-model.at(z[:4])["power"][1] / cap / TIE, z),
            }
        )
    res = minimize(
        lambda z: z[4],
        np.r_[x0, 1.0],
        jac=lambda z: np.r_[np.zeros(4), 1.0],
        method="SLSQP",
        bounds=[*bounds, (None, None)],
        constraints=cons,
        options={"ftol": 1e-14, "maxiter": 300},
    )
    return np.clip(res.x[:4], lo, hi)


def _pad(jac: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A Jacobian in theta, padded with zero columns for the epigraph variable when present."""
    return jac if x.size == 4 else np.hstack([jac, np.zeros((jac.shape[0], x.size - 4))])


def _starts(score: np.ndarray, pts: np.ndarray, n: int, k: int) -> list[np.ndarray]:
    """The best k grid-local minima of ``score`` (inf = excluded), then the best points overall."""
    from scipy import ndimage  # here: scipy is a second of every worker's collection

    grid = score.reshape((n,) * 4)
    low = ndimage.minimum_filter(grid, size=3, mode="constant", cval=np.inf)
    local = np.flatnonzero(np.isfinite(grid) & (grid <= low))
    order = list(local[np.argsort(score[local])][:k])
    order += [i for i in np.argsort(score)[: k // 2] if np.isfinite(score[i]) and i not in order]
    return [pts[i] for i in order]


def reference_optimum(
    spec: VehicleSpec, payload: Payload, *, step_deg: float = 5.0, starts: int = 12
) -> Reference | None:
    """The brute-force optimum, or None when no feasible morphology was found."""
    lo, hi = spec.theta_bounds_rad
    n = round(math.degrees(hi - lo) / step_deg) + 1
    g = np.linspace(lo, hi, n)
    pts = g[np.indices((n,) * 4).reshape(4, -1).T]
    model = _Model(spec, payload)
    cols = {
        k: np.concatenate([model.columns(pts[i : i + 20000])[k] for i in range(0, len(pts), 20000)])
        for k in ("power", "rows", "cons", "equal")
    }
    feas = np.all(cols["cons"] >= 0.0, axis=1)
    if feas.any():
        power = np.where(feas, cols["power"][:, 0], np.inf)
        p_ref = float(power[feas].min())
    else:  # a feasible set between the grid points (near the limit of what the vehicle carries)
        power = np.clip(-cols["cons"], 0.0, None).max(axis=1)  # start from the least infeasible
        p_ref = float(np.median(cols["power"]))

    def feasible(x: np.ndarray) -> bool:
        return bool(np.all(model.at(x)["cons"][0] >= -1e-9))

    eta_opt = [
        x for x in (_slsqp(model, x0, "power", p_ref, None) for x0 in _starts(power, pts, n, starts)) if feasible(x)
    ]
    if not eta_opt:
        return None
    p_opt = [float(model.at(x)["power"][0][0]) for x in eta_opt]
    p_star = min(p_opt)
    p_equal = 4.0 * spec.rotor.gamma_w_per_n1_5 * (model.weight / 4.0) ** 1.5
    equal = p_star <= p_equal * (1.0 + TIE)
    if equal:
        near = feas & (np.abs(cols["equal"]).max(axis=1) <= 0.02) if feas.any() else np.zeros(len(pts), bool)
        c_score = np.where(near, cols["rows"].max(axis=1), np.inf)
        seeds = _starts(c_score, pts, n, 2 * starts) + [
            x for x, p in zip(eta_opt, p_opt, strict=True) if p <= p_equal * (1 + TIE)
        ]
        cap = None
    else:
        seeds = [x for x, p in zip(eta_opt, p_opt, strict=True) if p <= p_star * (1 + 1e-6)]
        cap = p_star * (1.0 + TIE)
    best, best_row = None, math.inf
    for x0 in seeds:
        x = _slsqp(model, x0, "c", p_ref, cap)
        m = model.at(x)
        ok = feasible(x) and (
            np.max(np.abs(m["equal"][0])) < 1e-8 if equal else m["power"][0][0] <= p_star * (1.0 + 2 * TIE)
        )
        row = float(m["rows"][0].max())
        if ok and row < best_row:
            best, best_row = x, row
    if best is None:
        best = eta_opt[int(np.argmin(p_opt))]
    fig = evaluate(spec, best, payload)
    return Reference(best, float(fig.power_w), float(fig.controllability), equal)
