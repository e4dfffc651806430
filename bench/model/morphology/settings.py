"""Search sizes and tolerances of the exact solver, and its evaluation counter."""

from __future__ import annotations

from dataclasses import dataclass, field

from bench.model.morphology.active_set import PolishSettings
from bench.model.morphology.kkt import KKTSettings

#: relative tolerance on eta for "maximises eta": eta >= eta_max (1 - ETA_REL_TOL)
ETA_REL_TOL = 1e-9


@dataclass(frozen=True)
class ExactSettings:
    """Search sizes of the exact solver (defaults tuned on the paper's payload grid)."""

    chart_grid: int = 48  # points per axis of the cold (theta_1, theta_2) grid
    chart_candidates: int = 3  # separated local maxima refined further
    zoom_points: int = 11  # per axis, per round
    zoom_rounds: int = 2
    zoom_shrink: float = 4.0
    polish_window: float = 1e-3  # polish the zoomed maxima within this fraction of the best C
    retry_widen: float = 4.0  # a polish that certifies nothing is retried with near_rad x this
    #: coarse chart grid that must not beat a warm answer by > 0.1 % (nor, for an unreachable
    #: warm answer, hold any equal-thrust morphology)
    warm_check_grid: int = 16
    #: the warm path also continues its answer's mirror images under the symmetries that move
    #: the payload by at most this (their basins' C are then too close for the coarse grid)
    rival_radius_m: float = 0.02
    theta_grid: int = 7  # points per axis of the 4-D grid (unreachable case)
    theta_starts: int = 3  # SLSQP starts from the best feasible grid points
    polish: PolishSettings = field(default_factory=PolishSettings)
    kkt: KKTSettings = field(default_factory=KKTSettings)  # Newton of the warm path


class Counter:
    """Batched kernel evaluations made so far (reported as ``MorphologyResult.iterations``)."""

    def __init__(self) -> None:
        self.n = 0
