"""Optimal-morphology solvers side by side: the paper's grid and payloads on the body's symmetry axes.

Cases (1 kg, reference vehicle, 0.18 m rotor spacing): the paper's grid (+x, +y, the diagonal;
0-20 cm) and the other symmetry axes (-x, -y, the other diagonal and the fourth half-diagonal;
5-20 cm), where mirror-image optima and saddles on the fixed set make the search hardest.
Methods, each timed by this benchmark around the call (``bench.model`` keeps no clock):

* exact, cold: ``optimal_morphology(spec, payload)``;
* exact, warm: warm-started from the exact answer for the payload moved by (+4, -3) mm, as an
  online re-solve after a small change of the payload estimate;
* eq (10) as printed: ``optimal_morphology(spec, payload, method="paper")`` from the X
  configuration (its gains and stopping rule: ``paper.PaperSettings``, docs/model.md);
* eq (10) the fair way: cold from X nudged off its symmetric set by the same generic
  direction the exact solver moves its symmetric starts by (``exact._NUDGE_RAD``: from X
  itself the iterates keep the payload's mirror symmetry and stop on a saddle at the
  diagonals), and warm from its own previous answer (its fair cold answer for the payload moved
  by the same step), as the paper iterates it in flight;
* SLSQP 4-D: SciPy SLSQP on the raw problem from the X configuration, lexicographic in two runs
  (least power, then most C with power <= P1, so it cannot spend the 1e-9 efficiency tie band
  on C), central differences of
  ``metrics.evaluate`` in one batched call per point.

Times are the median over interleaved rounds (each round runs every method on every case once:
a shared two-core machine's speed drifts, and this way the drift reaches all methods alike; the
ratios, from the same run, matter more than the absolute figures). ``MorphologyResult.figures``
is computed on first access and is not in the times. Then a cProfile of the exact solver's cold
and warm solves on the same cases says where its time goes (after a note on the numba kernels
tried and not adopted). A last section compares ``metrics.evaluate`` with its plain-float path,
per call and inside the warm start's local solve (Newton on floats, the same Newton batched, and
the globalised batched SQP the warm path used before).
"""

from __future__ import annotations

import cProfile
import functools
import math
import os
import pstats
import statistics
import time
from collections.abc import Callable
from types import CodeType
from typing import Any

import numpy as np
from scipy.optimize import minimize

from bench.model.geometry import X_CONFIG_RAD, FloatArray
from bench.model.metrics import MorphologyFigures, evaluate, float_evaluator
from bench.model.morphology import MorphologyResult, exact, local, optimal_morphology, paper, paper_payload_cases
from bench.model.morphology import solve as solve_mod
from bench.model.morphology.local import minimise, newton
from bench.model.vehicle import Payload, VehicleSpec
from bench.vehicles import load_vehicle
from benchmarks.report import md_table, write_section

#: SciPy's SLSQP; its stubs' overloads do not cover callables returning arrays of either shape
_minimize: Callable[..., Any] = minimize

REPEATS = 5
#: issue 24: exact cold median and worst over the cases, exact warm median (after the 5 mm step)
TARGET_COLD_S, TARGET_COLD_WORST_S, TARGET_WARM_S = 1e-3, 3e-3, 0.2e-3
WARM_STEP_M = (0.004, -0.003)
#: the symmetry axes the paper's grid leaves out: (name, direction deg)
OTHER_AXES = (("-x", 180.0), ("-y", 270.0), ("anti-diag", 135.0), ("-diag", 225.0))


def cases() -> list[tuple[str, float, Payload]]:
    out = [(c.direction, c.distance_m, c.payload) for c in paper_payload_cases(1.0)]
    for name, ang in OTHER_AXES:
        a = math.radians(ang)
        for r in (0.05, 0.10, 0.15, 0.20):
            x, y = r * math.cos(a), r * math.sin(a)
            out.append((name, r, Payload(1.0, (0.0 if abs(x) < 1e-12 else x, 0.0 if abs(y) < 1e-12 else y))))
    return out


def slsqp_baseline(spec: VehicleSpec, payload: Payload) -> FloatArray:
    """Two-stage SLSQP on theta in R^4 from the X configuration (see the module docstring)."""
    lo, hi = spec.theta_bounds_rad
    h = 1e-6
    offs = np.vstack([np.zeros(4), np.eye(4) * h, -np.eye(4) * h])
    fmax, dmin = spec.rotor.max_thrust_n, spec.min_rotor_spacing_m
    cache: dict[bytes, tuple[FloatArray, ...]] = {}

    def at(x: FloatArray) -> tuple[FloatArray, ...]:
        key = x.tobytes()
        if key not in cache:
            fig = evaluate(spec, x[None] + offs, payload)
            cons = [fig.thrust_n / fmax, 1.0 - fig.thrust_n / fmax]
            if dmin is not None:
                cons.append(fig.spacing_m / dmin - 1.0)
            cols = (np.asarray(fig.power_w)[:, None], fig.sensitivity_n_s2_per_rad[:, :2], np.concatenate(cons, axis=1))
            cache[key] = tuple(v for c in cols for v in (c[0], (c[1:5] - c[5:9]).T / (2 * h)))
        return cache[key]

    p0 = float(at(X_CONFIG_RAD)[0][0])
    s1 = _minimize(
        lambda x: at(x)[0][0] / p0,
        X_CONFIG_RAD,
        jac=lambda x: at(x)[1][0] / p0,
        method="SLSQP",
        bounds=[(lo, hi)] * 4,
        constraints=[{"type": "ineq", "fun": lambda x: at(x)[4], "jac": lambda x: at(x)[5]}],
        options={"ftol": 1e-12, "maxiter": 200},
    )
    x1 = np.clip(s1.x, lo, hi)
    p1, g1 = float(at(x1)[0][0]), float(at(x1)[2].max())

    def c2(z: FloatArray) -> FloatArray:
        v = at(z[:4])
        return np.concatenate([z[4] - v[2] / g1, v[4], [1.0 - v[0][0] / (p1 * (1 + 1e-12))]])

    def c2_jac(z: FloatArray) -> FloatArray:
        v = at(z[:4])
        return np.vstack(
            [
                np.hstack([-v[3] / g1, np.ones((2, 1))]),
                np.hstack([v[5], np.zeros((len(v[5]), 1))]),
                np.hstack([-v[1] / (p1 * (1 + 1e-12)), np.zeros((1, 1))]),
            ]
        )

    s2 = _minimize(
        lambda z: z[4],
        np.r_[x1, 1.0],
        jac=lambda z: np.r_[np.zeros(4), 1.0],
        method="SLSQP",
        bounds=[(lo, hi)] * 4 + [(None, None)],
        constraints=[{"type": "ineq", "fun": c2, "jac": c2_jac}],
        options={"ftol": 1e-12, "maxiter": 200},
    )
    x2: FloatArray = np.clip(s2.x[:4], lo, hi)
    return x2 if np.all(c2(np.r_[x2, s2.x[4]])[2:] >= -1e-9) else x1


def as_good(a: MorphologyFigures, b: MorphologyFigures) -> bool:
    """a is lexicographically as good as b: less power, or the same power (within the 1e-9 tie
    band of "maximise eta") and C at least b's (1 - 1e-5). A point inside the band but off the
    equal-thrust set can buy ~1e-6 of C at a kink for 1e-12 of power (SLSQP does, at the
    diagonal's 10 cm): the exact solver keeps to the set, as docs/model.md defines."""
    if float(a.power_w) < float(b.power_w) * (1 - 1e-9):
        return True
    return float(a.power_w) <= float(b.power_w) * (1 + 1e-9) and float(a.controllability) >= float(
        b.controllability
    ) * (1 - 1e-5)


def _each(fn: Callable[[list[float]], object], points: list[list[float]]) -> list[object]:
    return [fn(t) for t in points]


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def scalar_vs_batched(spec: VehicleSpec, warm_starts: list[tuple[Payload, FloatArray]]) -> str:
    """evaluate (batched) against its plain-float path, per call and inside the warm start's
    local solve (the only place the plain-float path is used, with a straggling cold start)."""
    rng = np.random.default_rng(0)
    payload = Payload(1.0, (0.1, 0.0))
    one = float_evaluator(spec, payload)
    rows: list[list[object]] = []
    for n, what in ((1, "one morphology"), (21, "one start's stencil"), (144, "the warm path's 12 x 12 screen")):
        theta = rng.uniform(0.0, math.pi / 2, (n, 4))
        pts = theta.tolist()
        t_b = _median_time(functools.partial(evaluate, spec, theta, payload), 200)
        t_f = _median_time(functools.partial(_each, one, pts), 200)
        rows.append([f"{n} ({what})", f"{t_b * 1e6:.0f}", f"{t_f * 1e6:.0f}", f"{t_b / t_f:.1f}x"])
    calls = md_table(
        ["points", "evaluate, batched (us)", "float_evaluator, plain floats (us)", "floats faster by"], rows
    )
    ways: dict[str, list[float]] = {"newton_f": [], "newton_b": [], "sqp_b": []}
    evals: dict[str, list[int]] = {k: [] for k in ways}
    for payload, prev in warm_starts:
        # the exact solver's internals: the warm path's problem, from its 12 x 12 screen
        search = exact._Search(spec, payload, exact.ExactSettings())
        _theta, c_screen, _fig = search.chart_screen(12)
        reachable = bool(np.isfinite(c_screen).any())
        p0 = float(evaluate(spec, prev, payload).power_w)
        goal = exact._Goal(True, 1.0 / float(c_screen.max())) if reachable else exact._Goal(False, p0)
        items, x0 = search.prob.items(goal), prev[None]
        floats, batched = search.prob.on_floats(goal), search.prob.batched(goal, floats_up_to=0)
        for key, run_local in (
            ("newton_f", functools.partial(newton, floats, items, x0)),
            ("newton_b", functools.partial(newton, batched, items, x0)),
            ("sqp_b", functools.partial(minimise, batched, items, x0)),
        ):
            ways[key].append(_median_time(run_local, REPEATS))
            evals[key].append(run_local().evaluations)
    names = {
        "newton_f": "Newton on the KKT equations, stencils on plain floats (the warm path)",
        "newton_b": "the same Newton, stencils by batched evaluate",
        "sqp_b": "the globalised SQP (local.minimise), batched (the previous warm path)",
    }
    solves = md_table(
        ["local solve of the warm start (31 cases)", "median ms", "worst ms", "median evaluations"],
        [
            [names[k], f"{statistics.median(v) * 1e3:.2f}", f"{max(v) * 1e3:.2f}", f"{statistics.median(evals[k]):g}"]
            for k, v in ways.items()
        ],
    )
    return calls + "\n\n" + solves


NUMBA_NOTE = (
    "**Tried and not adopted: numba-compiled kernels** (branch `h24-solver`, measured 2026-12-24 under load "
    "3-5): cold 1.38 ms median / 2.60 ms worst, warm 0.49 ms, i.e. about 3x/2.4x faster than numpy (against "
    "numpy's 4.01 / 1.20 ms of the 2026-12-18 run on another machine; against this run's figures above, on "
    "this machine, more), but "
    "numba compiles them on first use for 1.5-2.5 min per machine (and after any edit), and every later "
    "process pays ~1.4 s (numba import and cache load) at its first solve against 0.02 s now; a CLI user's "
    "first `bench morphology` would wait minutes, and the suite spawns hundreds of processes. Without those "
    "costs gone the targets are not worth it. What remains in numpy: where main's solver spends its time, "
    "from a cProfile of {passes} passes of the {n} cold and the {n} warm solves above."
)


def _key(code: CodeType) -> tuple[str, int, str]:
    return (code.co_filename, code.co_firstlineno, code.co_name)


def _inner(fn: Callable[..., object], name: str = "fn") -> tuple[str, int, str]:
    """The pstats key of the function ``name`` defined inside ``fn``."""
    code = next(c for c in fn.__code__.co_consts if isinstance(c, CodeType) and c.co_name == name)
    return _key(code)


def _label(key: tuple[str, int, str]) -> str:
    file, _line, name = key
    if file == "~":
        return f"`{name}`"
    for root in ("bench/", "numpy/"):
        if root in file:
            file = file[file.rindex(root) :]
            break
    return f"`{file.removesuffix('.py').replace('/', '.')}.{name}`"


def profile_solves(
    spec: VehicleSpec, payloads: list[Payload], prevs: list[FloatArray], passes: int = 3
) -> tuple[str, dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """cProfile of the exact solver's cold and warm solves: the time by part of the search and
    the top functions by own time (both in % of the profiled time), the parts' shares, and calls
    per solve (batched ``evaluate``, plain-float stencils and points, and one ``evaluate``'s floor)."""
    runs: dict[str, Callable[[], object]] = {
        "cold": lambda: [optimal_morphology(spec, p) for p in payloads],
        "warm": lambda: [optimal_morphology(spec, p, warm_start=w) for p, w in zip(payloads, prevs, strict=True)],
    }
    stats: dict[str, Any] = {}
    plain: dict[str, float] = {}
    profiled: dict[str, float] = {}
    for k, go in runs.items():
        t0 = time.perf_counter()
        for _ in range(passes):
            go()
        plain[k] = (time.perf_counter() - t0) / (passes * len(payloads))
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        for _ in range(passes):
            go()
        prof.disable()
        profiled[k] = (time.perf_counter() - t0) / (passes * len(payloads))
        stats[k] = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    evaluate_k = _key(evaluate.__code__)
    columns_k = _key(exact._Problem.columns.__code__)
    batched_k, floats_k = _inner(exact._Problem.batched), _inner(exact._Problem.on_floats)
    unreachable_k = _key(exact._Search._cold_unreachable.__code__)
    point_k = _inner(float_evaluator, "figures")
    floor_s = _median_time(functools.partial(evaluate, spec, X_CONFIG_RAD[None], payloads[0]), 200)

    def cum(st: Any, key: tuple[str, int, str]) -> float:
        return float(st[key][3]) if key in st else 0.0

    def edge(st: Any, key: tuple[str, int, str], caller: tuple[str, int, str]) -> float:
        return float(st[key][4].get(caller, (0, 0, 0.0, 0.0))[3]) if key in st else 0.0

    parts: dict[str, dict[str, float]] = {}
    calls: dict[str, dict[str, float]] = {}
    for k, st in stats.items():
        total = sum(float(v[2]) for v in st.values())
        screen = (
            cum(st, _key(exact._Search.chart_screen.__code__))
            + edge(st, evaluate_k, unreachable_k)
            + edge(st, columns_k, unreachable_k)
        )
        on_floats = cum(st, floats_k)
        batched = cum(st, batched_k) - edge(st, floats_k, batched_k)
        solver = cum(st, _key(local.minimise.__code__)) + cum(st, _key(local.newton.__code__)) - on_floats - batched
        flies = cum(st, _key(solve_mod._flies.__code__))
        parts[k] = {
            "screen": screen / total,
            "batched": batched / total,
            "floats": on_floats / total,
            "solver": solver / total,
            "flies": flies / total,
            "rest": 1.0 - (screen + batched + on_floats + solver + flies) / total,
        }
        n_solves = passes * len(payloads)
        calls[k] = {
            "evaluate": (st[evaluate_k][1] if evaluate_k in st else 0) / n_solves,
            "floats": (st[floats_k][1] if floats_k in st else 0) / n_solves,
            "points": (st[point_k][1] if point_k in st else 0) / n_solves,
            "floor_s": floor_s,
        }
    names = {
        "screen": "screens: the 32 x 32 chart (cold) / 12 x 12 chart with the warm starts' first stencils (warm), "
        "or the 7^4 box grid (unreachable cases): one batched `evaluate` each",
        "batched": "stencils of finite differences by batched `evaluate` (more than 21 points: several starts)",
        "floats": "stencils on plain floats (`float_evaluator`, one start: 9 points for the gradient, 21 with the "
        "Hessian's diagonal pairs) and their columns",
        "solver": "the local solver's own work: QP / null-space steps, `numpy.linalg` (svd, eigh, solve, pinv), "
        "certificates, line search",
        "flies": "`solve._flies`: the answer's figures again (one batched `evaluate`) for the thrust check",
        "rest": "the rest: symmetry orbits and nudges, grid starts, validation, result",
    }
    part_rows = [[names[p], f"{100 * parts['cold'][p]:.0f}", f"{100 * parts['warm'][p]:.0f}"] for p in names]
    part_rows.append(
        [
            "calls per solve: batched `evaluate` / plain-float stencils",
            f"{calls['cold']['evaluate']:.1f} / {calls['cold']['floats']:.1f}",
            f"{calls['warm']['evaluate']:.1f} / {calls['warm']['floats']:.1f}",
        ]
    )
    part_rows.append(
        [
            "ms per solve, without / under the profiler (its overhead inflates the many small Python calls)",
            f"{plain['cold'] * 1e3:.2f} / {profiled['cold'] * 1e3:.2f}",
            f"{plain['warm'] * 1e3:.2f} / {profiled['warm'] * 1e3:.2f}",
        ]
    )
    by_part = md_table(["where the time goes (% of the profiled time)", "cold %", "warm %"], part_rows)
    own: dict[str, dict[tuple[str, int, str], tuple[float, float]]] = {}
    for k, st in stats.items():
        total = sum(float(v[2]) for v in st.values())
        own[k] = {key: (float(v[2]) / total, v[1] / (passes * len(payloads))) for key, v in st.items()}
    top: list[tuple[str, int, str]] = []
    for k in ("cold", "warm"):
        for key in sorted(own[k], key=lambda q: -own[k][q][0])[:8]:
            if key not in top:
                top.append(key)
    top.sort(key=lambda q: -(own["cold"].get(q, (0.0, 0.0))[0] + own["warm"].get(q, (0.0, 0.0))[0]))
    fn_rows = [
        [
            _label(q),
            *(
                f"{100 * own[k].get(q, (0.0, 0.0))[0]:.1f} ({own[k].get(q, (0.0, 0.0))[1]:.1f} calls)"
                for k in ("cold", "warm")
            ),
        ]
        for q in top
    ]
    by_fn = md_table(["function (own time, % of the profiled time; calls per solve)", "cold", "warm"], fn_rows)
    return by_part + "\n\n" + by_fn, parts, calls


def run() -> str:
    spec = load_vehicle()
    all_cases = cases()
    load_before = os.getloadavg()
    nudged_x = np.clip(X_CONFIG_RAD + exact._NUDGE_RAD, *spec.theta_bounds_rad)
    prevs, paper_prevs = [], []
    for _name, _dist, payload in all_cases:
        x, y = payload.pos_body_m
        moved = Payload(payload.mass_kg, (x + WARM_STEP_M[0], y + WARM_STEP_M[1]))
        prevs.append(optimal_morphology(spec, moved).theta_rad)
        # eq (10)'s own previous answer: its fair cold answer for the moved payload
        paper_prevs.append(optimal_morphology(spec, moved, method="paper", warm_start=nudged_x).theta_rad)
    # each method gets the case's index: the warm ones read their previous answer
    methods: dict[str, Callable[[Payload, int], MorphologyResult | FloatArray]] = {
        "cold": lambda p, _i: optimal_morphology(spec, p),
        "warm": lambda p, i: optimal_morphology(spec, p, warm_start=prevs[i]),
        "paper": lambda p, _i: optimal_morphology(spec, p, method="paper"),
        "paper_cold": lambda p, _i: optimal_morphology(spec, p, method="paper", warm_start=nudged_x),
        "paper_warm": lambda p, i: optimal_morphology(spec, p, method="paper", warm_start=paper_prevs[i]),
        "slsqp": lambda p, _i: slsqp_baseline(spec, p),
    }
    # interleaved rounds: each round times every method on every case once (a shared machine's
    # speed drifts; this way the drift reaches all methods alike), then the median per case
    laps: dict[str, list[list[float]]] = {k: [[] for _ in all_cases] for k in methods}
    out: dict[str, list[MorphologyResult | FloatArray]] = {k: [np.zeros(4)] * len(all_cases) for k in methods}
    for _ in range(REPEATS):
        for i, (_name, _dist, payload) in enumerate(all_cases):
            for k, fn in methods.items():
                t0 = time.perf_counter()
                out[k][i] = fn(payload, i)
                laps[k][i].append(time.perf_counter() - t0)
    load_after = os.getloadavg()
    results: dict[str, list[MorphologyResult]] = {
        k: [r for r in v if isinstance(r, MorphologyResult)] for k, v in out.items() if k != "slsqp"
    }
    answers = {k: [r.theta_rad if isinstance(r, MorphologyResult) else r for r in v] for k, v in out.items()}
    t = {k: [statistics.median(v) for v in laps[k]] for k in methods}
    rivals = ("paper", "paper_cold", "paper_warm", "slsqp")
    good = {k: 0 for k in ("warm", *rivals)}
    # exact / eq (10) fair, per case (below 1: the exact solver is faster)
    ratio = {
        "paper_cold": [t["cold"][i] / t["paper_cold"][i] for i in range(len(all_cases))],
        "paper_warm": [t["warm"][i] / t["paper_warm"][i] for i in range(len(all_cases))],
    }
    time_rows: list[list[object]] = []
    quality_rows: list[list[object]] = []
    for i, (name, dist, payload) in enumerate(all_cases):
        figs = {k: evaluate(spec, answers[k][i], payload) for k in methods}
        ex = figs["cold"]
        good["warm"] += as_good(figs["warm"], ex) and as_good(ex, figs["warm"])
        for k in rivals:
            good[k] += as_good(ex, figs[k])
        kept = results["warm"][i].warm_started
        capped = {k: "" if results[k][i].certified else "!" for k in ("paper", "paper_cold", "paper_warm")}
        time_rows.append(
            [
                name,
                f"{dist * 100:g}",
                f"{t['cold'][i] * 1e3:.2f}",
                f"{t['warm'][i] * 1e3:.2f}" + ("" if kept else "*"),
                f"{t['paper'][i] * 1e3:.2f}" + capped["paper"],
                f"{t['paper_cold'][i] * 1e3:.2f}" + capped["paper_cold"],
                f"{t['paper_warm'][i] * 1e3:.2f}" + capped["paper_warm"],
                f"{t['slsqp'][i] * 1e3:.1f}",
                f"{ratio['paper_cold'][i]:.3g}",
                f"{ratio['paper_warm'][i]:.3g}",
            ]
        )
        quality_rows.append(
            [
                name,
                f"{dist * 100:g}",
                "/".join(f"{v:.1f}" for v in np.degrees(answers["cold"][i])),
                *(f"{float(figs[k].power_w):.3f}" for k in ("cold", *rivals)),
                *(f"{float(figs[k].controllability):.3f}" for k in ("cold", *rivals)),
            ]
        )
    n = len(all_cases)
    med = {k: statistics.median(v) for k, v in t.items()}
    worst = {k: max(v) for k, v in t.items()}
    steps = {k: [r.iterations for r in results[k]] for k in ("paper", "paper_cold", "paper_warm")}
    stuck = {
        k: [(all_cases[i][0], all_cases[i][1], t[k][i]) for i, r in enumerate(results[k]) if not r.certified]
        for k in steps
    }
    cap = paper.PaperSettings().max_iter
    # what eq (10) as printed does in its few steps, and where it ends short of the exact answer
    p_gap, c_gap = [], []
    for i, (_name, _dist, payload) in enumerate(all_cases):
        ex, pa = evaluate(spec, answers["cold"][i], payload), evaluate(spec, answers["paper"][i], payload)
        p_gap.append(float(pa.power_w) - float(ex.power_w))
        if abs(p_gap[-1]) <= 1e-9 * float(ex.power_w):
            c_gap.append(1.0 - float(pa.controllability) / float(ex.controllability))
    more_power = [g for g in p_gap if g > 1e-9 * 700.0]
    less_c = [g for g in c_gap if g > 1e-5]
    cold_evals = [r.iterations for r in results["cold"]]
    warm_evals = [r.iterations for r in results["warm"]]
    warm_kept = sum(r.warm_started for r in results["warm"])

    def ms(k: str) -> list[object]:
        return [f"{med[k] * 1e3:.2f}", f"{worst[k] * 1e3:.2f}"]

    def steps_of(k: str) -> str:
        capped = len(stuck[k])
        return f"median {statistics.median(steps[k]):g} steps (at most {max(steps[k])}" + (
            f"; {capped} case{'s' * (capped != 1)} stopped by the {cap}-step cap)" if capped else ")"
        )

    def ratios(k: str) -> str:
        r, ex = ratio[k], k.removeprefix("paper_")
        return (
            f"exact {ex} / this: {med[ex] / med[k]:.2f} (medians); per case {min(r):.3g}-{max(r):.3g} (median "
            f"{statistics.median(r):.2f}), exact faster in {sum(v < 1.0 for v in r)}/{n}"
        )

    summary: list[list[object]] = [
        ["exact cold", *ms("cold"), f"median evaluations {statistics.median(cold_evals):g} (at most {max(cold_evals)})",
         "reference"],
        ["exact warm (5 mm step)", *ms("warm"), f"warm answer kept in {warm_kept}/{n}; median evaluations "
         f"{statistics.median(warm_evals):g}", f"{good['warm']}/{n} equal to cold"],
        ["eq (10) as printed, from X", *ms("paper"), f"{steps_of('paper')}; exact cold / this: "
         f"{med['cold'] / med['paper']:.2f} (medians)", f"exact as good in {good['paper']}/{n}"],
        ["eq (10) fair cold: from X nudged", *ms("paper_cold"), f"{steps_of('paper_cold')}; {ratios('paper_cold')}",
         f"exact as good in {good['paper_cold']}/{n}"],
        ["eq (10) fair warm: from its previous answer", *ms("paper_warm"),
         f"{steps_of('paper_warm')}; {ratios('paper_warm')}", f"exact as good in {good['paper_warm']}/{n}"],
        ["SLSQP 4-D", *ms("slsqp"), f"exact cold / this: {med['cold'] / med['slsqp']:.2f} (medians)",
         f"exact as good in {good['slsqp']}/{n}"],
    ]  # fmt: skip
    time_header = ["dir", "cm", "exact cold ms", "exact warm ms", "eq (10) X ms", "eq (10) fair cold ms",
                   "eq (10) fair warm ms", "SLSQP ms", "exact cold / eq (10) fair cold",
                   "exact warm / eq (10) fair warm"]  # fmt: skip
    quality_header = ["dir", "cm", "exact theta (deg)", "P exact W", "P eq (10) X W", "P eq (10) fair cold W",
                      "P eq (10) fair warm W", "P SLSQP W", "C exact", "C eq (10) X", "C eq (10) fair cold",
                      "C eq (10) fair warm", "C SLSQP"]  # fmt: skip

    def verdict(ok: bool) -> str:
        return "met" if ok else "**not met**"

    targets = md_table(
        ["target (issue 24)", "measured", ""],
        [
            [f"exact cold median <= {TARGET_COLD_S * 1e3:g} ms", f"{med['cold'] * 1e3:.2f} ms",
             verdict(med["cold"] <= TARGET_COLD_S)],
            [f"exact cold worst <= {TARGET_COLD_WORST_S * 1e3:g} ms", f"{worst['cold'] * 1e3:.2f} ms",
             verdict(worst["cold"] <= TARGET_COLD_WORST_S)],
            [f"exact warm median (5 mm step) <= {TARGET_WARM_S * 1e3:g} ms", f"{med['warm'] * 1e3:.2f} ms",
             verdict(med["warm"] <= TARGET_WARM_S)],
            ["exact as good as eq (10) (as printed, fair cold, fair warm) and SLSQP in every case",
             ", ".join(f"{good[k]}/{n}" for k in rivals), verdict(all(good[k] == n for k in rivals))],
        ],
    )  # fmt: skip
    load = max(load_before[0], load_after[0])
    load_note = (
        f" The machine was shared: load average {load_before[0]:.1f} before the timed rounds and "
        f"{load_after[0]:.1f} after (2 cores), so the absolute times are inflated; the ratios hold better."
        if load > 1.5
        else ""
    )

    def stuck_text(k: str, what: str) -> str:
        if not stuck[k]:
            return f"{what} stopped on its tolerance in every case"
        where = ", ".join(f"{d} {r * 100:g} cm ({s:.2f} s)" for d, r, s in stuck[k])
        return f"{what} ran into the {cap}-step cap without converging in {len(stuck[k])}/{n}: {where}"

    def cycle_text(k: str) -> str:
        """How a capped run ends: its last two steps, from the first capped case of row ``k``."""
        i = next(i for i, r in enumerate(results[k]) if not r.certified)
        start = nudged_x if k == "paper_cold" else paper_prevs[i]
        payload = all_cases[i][2]
        last = [paper.solve(spec, payload, paper.PaperSettings(max_iter=m), start).theta_rad for m in (cap - 2, cap)]
        before = paper.solve(spec, payload, paper.PaperSettings(max_iter=cap - 1), start).theta_rad
        step = math.degrees(float(np.abs(last[1] - before).max()))
        back = math.degrees(float(np.abs(last[1] - last[0]).max()))
        return (
            f" How such a run ends ({all_cases[i][0]} {all_cases[i][1] * 100:g} cm, {k.replace('paper_', 'fair ')}): "
            f"its last step moves an arm {step:.4f} deg, above the {paper.PaperSettings().tol_deg:g} deg tolerance, "
            f"and two steps bring it back to within {back:.1e} deg: a 2-cycle next to the answer "
            f"({'/'.join(f'{v:.2f}' for v in np.degrees(last[1]))} deg against the exact "
            f"{'/'.join(f'{v:.2f}' for v in np.degrees(answers['cold'][i]))} deg) that the cap ends."
        )

    fair_more_power = sum(
        float(evaluate(spec, answers["paper_cold"][i], p).power_w)
        > float(evaluate(spec, answers["cold"][i], p).power_w) * (1 + 1e-9)
        for i, (_n, _d, p) in enumerate(all_cases)
    )
    capped_any = any(stuck[k] for k in ("paper_cold", "paper_warm"))
    prose = (
        f"Exact / eq (10) fair, in time: cold {med['cold'] / med['paper_cold']:.2f} (median against median; per "
        f"case median {statistics.median(ratio['paper_cold']):.2f}, the exact solver faster in "
        f"{sum(v < 1.0 for v in ratio['paper_cold'])}/{n}), warm {med['warm'] / med['paper_warm']:.2f} (per case "
        f"median {statistics.median(ratio['paper_warm']):.2f}, faster in {sum(v < 1.0 for v in ratio['paper_warm'])}"
        f"/{n}). "
        f"The step cap, `paper.PaperSettings.max_iter`, is {cap} on main: {stuck_text('paper_cold', 'fair cold')}; "
        f"{stuck_text('paper_warm', 'fair warm')}; {stuck_text('paper', 'as printed')}"
        + (
            f" (`!` in the table: timed as it is; the fair rows' worst times are the cap, their medians the "
            f"fairer figure).{cycle_text(next(k for k in ('paper_cold', 'paper_warm') if stuck[k]))}"
            if capped_any
            else "."
        )
        + f" From the nudged start eq (10) ends at more power than the exact answer in {fair_more_power}/{n} cases. "
        f"eq (10) as printed, tuned to its fastest gains that still converge, takes a median of "
        f"{statistics.median(steps['paper']):g} steps (at most {max(steps['paper'])}) from the X configuration, "
        "each one batched evaluation of an 8-point gradient stencil: a local ascent from one start, without a "
        f"certificate. It ends at more power in {len(more_power)}/{n} cases (the diagonals at 15-20 cm, up to "
        f"{max(more_power, default=0.0):.2f} W more: X is a saddle there and its iterates keep the mirror "
        f"symmetry) and at a lower C in {len(less_c)} of the other {len(c_gap)} (up to "
        f"{100 * max(less_c, default=0.0):.1f} % lower: it stops where its two terms balance, and at the centre "
        "it stays at X). The exact solver screens the whole feasible set (the valid completions of a 32 x 32 "
        "chart, or 2401 box points, in one batched call), solves from every start within 1 % of the best grid "
        f"value and certifies each optimum: a median of {statistics.median(cold_evals):g} evaluations of the "
        f"problem (at most {max(cold_evals)}). Warm, it still screens a 12 x 12 chart (one batched call) and "
        f"certifies its Newton steps (a median of {statistics.median(warm_evals):g} evaluations with the screen)."
    )
    profile_md, parts, calls = profile_solves(spec, [p for _n, _d, p in all_cases], prevs)
    pc, pw = ({k: round(100 * v) for k, v in parts[w].items()} for w in ("cold", "warm"))
    attack = (
        f"Cold, the local solver's own work (the SQP's QP and null-space steps: `numpy.linalg` calls on small "
        f"matrices per start and step, each with numpy's per-call overhead, plus the Python around them) is the "
        f"largest part ({pc['solver']} %), then the screen ({pc['screen']} %) and the "
        f"finite-difference stencils ({pc['batched'] + pc['floats']} %, batched and on floats). Warm, the "
        f"plain-float stencils ({calls['warm']['points']:.0f} `float_evaluator` points a solve and their "
        f"columns, {pw['floats']} %) "
        f"and Newton's own loop ({pw['solver']} %) lead, then the 12 x 12 screen ({pw['screen']} %) and "
        f"`solve._flies` ({pw['flies']} %), which evaluates the answer's figures once more although the "
        "solver has them. A batched `evaluate` has a floor of its own, whatever the batch (the scalar-path table "
        f"below: one point against 144; {calls['warm']['floor_s'] * 1e3:.2f} ms for one point in this run), and "
        f"the warm path makes {calls['warm']['evaluate']:.0f} a solve (the screen and `_flies`): "
        f"{calls['warm']['evaluate'] * calls['warm']['floor_s'] * 1e3:.2f} ms of floor against the warm target "
        f"of {TARGET_WARM_S * 1e3:g} ms. What to attack, in that order: the "
        "warm path's second `evaluate` (hand `_flies` the thrusts the solver computed), the screen's floor "
        "(a smaller or cached chart for the warm path), stencils with fewer points (forward differences, or "
        "analytic derivatives where the figures allow them), and the SQP's per-step numpy calls on small "
        "matrices (plain-float algebra instead of `numpy.linalg` where the sizes are fixed)."
    )
    return "\n\n".join(
        [
            f"{n} payloads of 1 kg: the paper's grid and the other symmetry axes, reference vehicle with the "
            "0.18 m rotor spacing; theta as in the paper's eq (1). Times: median wall time of repeated calls "
            f"in {REPEATS} interleaved rounds, ms (`*`: the warm answer was not kept and the cold search ran; "
            f"`!`: eq (10) hit its {cap}-step cap without converging). P the hover power (W), C in "
            "(rad/s^2)/N. 'As good': less power, or the same power (1e-9) and C at least the other's "
            "(1 - 1e-5; inside the 1e-9 band SLSQP buys 1.2e-6 of C off the equal-thrust set at the diagonals' "
            "10 cm). eq (10) fair: cold from X + (0.7, -1.1, 0.9, -0.5) deg (`exact._NUDGE_RAD`, the exact "
            "solver's nudge off a symmetric set), warm from its own fair cold answer for the payload 5 mm "
            f"away (the exact warm row's step).{load_note}",
            targets,
            md_table(["method", "median ms", "worst ms", "work and speed", "quality"], summary),
            md_table(time_header, time_rows),
            md_table(quality_header, quality_rows),
            prose,
            NUMBA_NOTE.format(passes=3, n=n),
            profile_md,
            attack,
            "**The scalar path.** `metrics.float_evaluator` against `metrics.evaluate` (median per call), and "
            "inside the one place it is used, the warm start's local solve (with a cold start that runs alone):",
            scalar_vs_batched(spec, [(p, prevs[i]) for i, (_n, _d, p) in enumerate(all_cases)]),
        ]
    )


def main() -> None:
    md = run()
    print(md)
    write_section("morphology", "Optimal morphology solvers", md)


if __name__ == "__main__":
    main()
