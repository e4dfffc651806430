"""The companion's decision logic: samples in, actions and records out, no I/O.

What the paper's Jetson Nano does (§IV): estimate the mass properties (in hover by eq 11-14,
:mod:`bench.companion.estimator`; or, with ``estimator="dynamic"``, from the whole rigid-body balance
in any flight, :mod:`bench.companion.dynamic_estimator`), choose the optimal morphology for the
estimated payload, move the arms there, and keep the flight controller's model (``MQ_ARMn_DEG``,
``MQ_MASS``, ``MQ_COG_X/Y``, ``MQ_J**``: eq 13 at the measured angles) equal to the vehicle that is really there.

The morphology comes from one of two solvers (``solver``): ``exact``, the bench's exact
lexicographic solver (eta first, then C) warm-started from the previous answer, or ``paper``, eq (10)
as the paper runs it: gradient steps in time, at most :attr:`Policy.paper_steps` for each new
estimate, each time from its previous answer (the X configuration at first). The two differ where
eq (10)'s ascent stops short of the exact optimum: on the diagonals, and after a drop, where eq (10)
walks back toward X while the exact solver goes to the bare vehicle's pinwheel (``docs/results.md``).

Modes (:data:`MODES`): ``adaptive`` estimates, morphs and pushes the model (the paper's method);
``morph`` estimates and morphs but pushes nothing, so the flight controller keeps its nominal X
model (the paper's "morphing quadrotor with the conventional controller", and what a stock PX4
allows in flight); ``estimate-only`` moves nothing; ``fixed`` has no servos (the arms are the X).

Firmware (``firmware``, what the flight controller's parameter list says:
:attr:`bench.devices.vehicle.companion_link.CompanionLink.firmware`): ``modified`` takes the model
of the ``MQ_*`` contract in flight; ``stock`` PX4 has no ``MQ_*``, and its allocator takes the
``CA_ROTORn_PX/PY`` geometry only while disarmed. Against stock PX4 ``adaptive`` cannot run:
:func:`resolve_mode` turns it into ``morph`` with a one-line note, and the decisions say that the
allocator keeps the geometry it was armed with. With ``push_geometry_on_land`` the companion hands
that allocator the geometry of the vehicle that is there once it has landed and disarmed (eq 1 at
the measured angles, minus the CoG of eq 13 with the estimated payload:
:func:`allocator_geometry`), so the next take-off flies it.

:class:`Companion` is driven by :meth:`Companion.on_flight`, :meth:`Companion.on_arms`,
:meth:`Companion.on_link` and :meth:`Companion.step`; ``step`` returns a :class:`Step` with what to
do (``move_rad``, ``hold``, ``push``) and what to record (``estimate``, ``decision``, ``log``). The
shell (:mod:`bench.companion.shell`) does it over MAVLink and Dynamixel; a lockstep simulation can
do it directly.

Hysteresis: the arms move only when the estimate the current morphology was chosen for (the
*basis*) and the new one differ by more than the noise (:attr:`Policy.noise_sigmas` sigmas of the
window mean, at least :attr:`Policy.min_mass_change_kg` / :attr:`Policy.min_cog_change_m`), or when
the predicted hover power saving of the new optimum is at least :attr:`Policy.min_saving_rel`; the
decision record says which.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from bench.companion.dynamic_estimator import DynamicEstimator, DynamicGates
from bench.companion.estimator import Gates, HoverEstimator, WindowEstimate
from bench.companion.samples import ArmsSample
from bench.devices.vehicle.firmware import FIRMWARES, Firmware
from bench.devices.vehicle.flight_sample import FlightSample
from bench.errors import BenchError
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.model.metrics import evaluate
from bench.model.morphology import MorphologyResult, optimal_morphology
from bench.model.vehicle import Payload, VehicleSpec

Mode = Literal["adaptive", "morph", "estimate-only", "fixed"]
MODES: tuple[Mode, ...] = get_args(Mode)
#: the modes that move the arms
MORPHING_MODES: tuple[Mode, ...] = ("adaptive", "morph")
Solver = Literal["exact", "paper"]
SOLVERS: tuple[Solver, ...] = get_args(Solver)
#: ``hover``: eq (11)-(14) over gated hover samples; ``dynamic``: the whole rigid-body balance
#: (:mod:`bench.companion.dynamic_estimator`), in the climb, a rocking hold and while the arms move
EstimatorKind = Literal["hover", "dynamic"]
ESTIMATORS: tuple[EstimatorKind, ...] = get_args(EstimatorKind)
#: said with every morphing decision against stock PX4
ARMED_GEOMETRY_NOTE = "stock PX4: the allocator keeps the geometry it was armed with"


def resolve_mode(mode: Mode, firmware: Firmware) -> tuple[Mode, str | None]:
    """The mode the companion can run against ``firmware``, and a one-line note when it is not ``mode``."""
    if firmware == "stock" and mode == "adaptive":
        return "morph", (
            "the flight controller lists no MQ_* parameters (stock PX4): it cannot take the adaptive model "
            "of eq (15)-(21), so the companion runs mode morph instead: it estimates and morphs the arms in "
            "flight while the allocator keeps the CA_ROTOR* geometry it was armed with"
        )
    return mode, None


def allocator_geometry(spec: VehicleSpec, theta_rad: np.ndarray, payload: Payload | None) -> dict[str, float]:
    """``CA_ROTORn_PX/PY`` for arms at ``theta_rad`` carrying ``payload``: eq (1) minus the CoG (eq 13).

    PX4's rotor positions are relative to the CoG (body FRD, m); rotor n is the paper's rotor n + 1.
    """
    mp = mass_properties(spec, theta_rad, payload)
    r = rotor_positions_body_m(theta_rad, spec.body.width_m, spec.arm.length_m)  # eq (1)
    out: dict[str, float] = {}
    for n in range(4):
        out[f"CA_ROTOR{n}_PX"] = float(r[n, 0] - mp.cog_body_m[0])
        out[f"CA_ROTOR{n}_PY"] = float(r[n, 1] - mp.cog_body_m[1])
    return out


@dataclass(frozen=True)
class Policy:
    """Rates and thresholds of the loop (see ``docs/companion.md``)."""

    #: a new estimate from the window this often (s)
    estimate_period_s: float = 0.5
    #: hysteresis: a change counts when larger than this many sigmas and these floors
    noise_sigmas: float = 3.0
    min_mass_change_kg: float = 0.03
    min_cog_change_m: float = 0.002
    #: ... or when the new optimum saves at least this fraction of the hover power
    min_saving_rel: float = 0.005
    #: below this estimated payload mass, carry none (its position is not observable)
    min_payload_kg: float = 0.05
    #: parameter pushes while the arms move, at most this often (s)
    push_period_s: float = 0.2
    #: the arms have arrived when every measured angle is this close to its goal and still (rad)
    arrived_tol_rad: float = math.radians(0.5)
    #: an estimate this far from the last good one, without a window restart, is a divergence (kg)
    diverge_mass_kg: float = 1.0
    #: ``solver="paper"``: eq (10) steps taken for each new estimate, from the previous answer
    paper_steps: int = 5
    #: the arms start a move only while the vehicle is this calm (tilt, largest body rate): an estimate
    #: in the take-off's transient may be good, but moving the arms in it tips the vehicle over
    move_tilt_max_rad: float = math.radians(15.0)
    move_rate_max_rad_s: float = 1.0


@dataclass(frozen=True)
class Decision:
    """One morphology decision: where the arms go (or stay) and why."""

    time_s: float
    move: bool
    reason: str
    theta_rad: tuple[float, ...]
    theta_meas_rad: tuple[float, ...]
    result: MorphologyResult | None
    saving_w: float


@dataclass
class Step:
    """What one :meth:`Companion.step` asks the shell to do and to record."""

    move_rad: tuple[float, ...] | None = None
    hold: bool = False
    #: parameters to set on the flight controller; ``final`` once the arms have arrived
    push: dict[str, float] | None = None
    final: bool = False
    estimate: WindowEstimate | None = None
    decision: Decision | None = None
    log: list[str] = field(default_factory=list)


def controller_params(spec: VehicleSpec, theta_rad: np.ndarray, payload: Payload | None) -> dict[str, float]:
    """``MQ_*`` for arms at ``theta_rad`` carrying ``payload``: mass, CoG, inertia (eq 13) and the arms."""
    mp = mass_properties(spec, theta_rad, payload)
    j = np.asarray(mp.inertia_body_kg_m2)
    params = {
        "MQ_MASS": float(mp.mass_kg),
        "MQ_COG_X": float(mp.cog_body_m[0]),
        "MQ_COG_Y": float(mp.cog_body_m[1]),
        "MQ_JXX": float(j[0, 0]),
        "MQ_JYY": float(j[1, 1]),
        "MQ_JZZ": float(j[2, 2]),
        "MQ_JXY": float(j[0, 1]),
        "MQ_JXZ": float(j[0, 2]),
        "MQ_JYZ": float(j[1, 2]),
    }
    params.update({f"MQ_ARM{n + 1}_DEG": math.degrees(float(t)) for n, t in enumerate(theta_rad)})
    return params


#: how close a pushed value must be to the last one sent to skip it (per parameter family)
_SAME = {"MQ_MASS": 0.005, "MQ_COG": 0.0005, "MQ_J": 2e-5, "MQ_ARM": 0.2}


def _tolerance(name: str) -> float:
    return next(v for k, v in _SAME.items() if name.startswith(k))


class Companion:
    """The paper's companion loop as a plain object (see the module docstring)."""

    def __init__(
        self,
        spec: VehicleSpec,
        mode: Mode = "adaptive",
        *,
        solver: Solver = "exact",
        estimator: EstimatorKind = "dynamic",
        gates: Gates = Gates(),
        dynamic_gates: DynamicGates = DynamicGates(),
        policy: Policy = Policy(),
        firmware: Firmware = "modified",
        push_geometry_on_land: bool = False,
    ) -> None:
        if firmware not in FIRMWARES:
            raise ValueError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
        if firmware == "stock" and mode == "adaptive":
            raise ValueError("stock PX4 cannot take the adaptive model: resolve_mode() gives the mode it can")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        if estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
        self.spec = spec
        self.firmware: Firmware = firmware
        #: stock firmware: push CA_ROTORn_PX/PY once landed and disarmed after a flight
        self.push_geometry_on_land = push_geometry_on_land and firmware == "stock" and mode in MORPHING_MODES
        self._flown = False
        self.mode: Mode = mode
        self.solver: Solver = solver
        self.policy = policy
        self.estimator_kind: EstimatorKind = estimator
        self.estimator: HoverEstimator | DynamicEstimator = (
            HoverEstimator(spec, gates) if estimator == "hover" else DynamicEstimator(spec, dynamic_gates)
        )
        self.theta_meas_rad: tuple[float, ...] = tuple(float(t) for t in X_CONFIG_RAD)
        self.goal_rad: tuple[float, ...] | None = None
        self.moving = False
        self.faulted_arms: tuple[int, ...] = ()
        self.link_ok = True
        self.airborne = False
        self.last_flight: FlightSample | None = None
        #: the last good estimate, and the one the current morphology was chosen for
        self.last_good: WindowEstimate | None = None
        self.basis: WindowEstimate | None = None
        self._result: MorphologyResult | None = None
        #: eq (10)'s iterate (``solver="paper"``): where its next steps start
        self._iterate_rad: np.ndarray | None = None
        self._next_estimate_s = 0.0
        self._next_push_s = 0.0
        self._sent: dict[str, float] = {}
        #: the last controller_params and what they were computed for
        self._params_key: tuple[tuple[float, ...], Payload | None] | None = None
        self._params_values: dict[str, float] = {}
        self._arrived_pending = False
        self._restarts_seen = 0
        self._accepted_seen = 0
        self.decisions: list[Decision] = []
        #: every usable estimate, in order (its ``time_s`` is the loop's clock)
        self.history: list[WindowEstimate] = []

    # --- inputs --------------------------------------------------------------------------------
    def on_flight(self, sample: FlightSample) -> None:
        self.airborne = sample.airborne
        self._flown = self._flown or sample.airborne
        self.last_flight = sample
        if self.mode == "fixed":  # no servos: the arms are the X configuration, always still
            x = tuple(float(t) for t in X_CONFIG_RAD)
            self.estimator.on_arms(ArmsSample(sample.time_s, (x[0], x[1], x[2], x[3]), False))
        self.estimator.on_flight(sample)

    def on_arms(self, sample: ArmsSample) -> None:
        self.theta_meas_rad = tuple(sample.theta_meas_rad)
        self.moving = sample.moving
        self.faulted_arms = tuple(sample.faulted_arms)
        self.estimator.on_arms(sample)

    def prime(self, est: WindowEstimate, now_s: float) -> Step:
        """Start from an estimate carried over from an earlier flight (on the ground, before arming).

        The morphology for its payload becomes the goal and ``est`` the basis the flight's own
        estimates are weighed against; once the arms have arrived the next :meth:`step` pushes the
        model (adaptive mode), as after any move. This is the between-flights step: a payload the
        vehicle carried before is known at take-off, where no estimator can see it (the feet carry
        the load until lift-off).
        """
        out = Step()
        if self.mode not in MORPHING_MODES:
            return out
        result = self._solve(self.payload_of(est) or Payload.none())
        self.last_good = self.basis = est
        self._result = result
        self.goal_rad = tuple(float(t) for t in result.theta_rad)
        self._arrived_pending = True
        out.move_rad = self.goal_rad
        out.decision = self._record(now_s, True, "carried over from the previous flight", result, 0.0)
        return out

    @property
    def settling(self) -> bool:
        """The arms are on their way to a goal, or the model for it is still to be pushed."""
        return self._arrived_pending

    def on_link(self, ok: bool) -> None:
        self.link_ok = ok

    def confirmed(self, values: Mapping[str, float]) -> None:
        """The flight controller echoed these values (the shell confirms pushes)."""
        self._sent.update(values)

    # --- the loop ------------------------------------------------------------------------------
    def step(self, now_s: float) -> Step:
        out = Step()
        if self.mode == "fixed":
            self.theta_meas_rad = tuple(float(t) for t in X_CONFIG_RAD)
        fault_new = self._check_faults(now_s, out)
        if now_s >= self._next_estimate_s:
            self._next_estimate_s = now_s + self.policy.estimate_period_s
            self._take_estimate(now_s, out)
        if self.mode not in MORPHING_MODES:
            return out
        if not self.link_ok:
            if self.moving or self._arrived_pending:
                out.hold = True
                self._arrived_pending = False
                self.goal_rad = self.theta_meas_rad
                out.log.append("MAVLink link lost: holding the arms where they are")
            return out
        if out.estimate is not None and out.estimate.usable and not self.faulted_arms and self.airborne:
            self._decide(now_s, out.estimate, out)
        self._push(now_s, out, force=fault_new)
        self._push_geometry_if_landed(now_s, out)
        return out

    def _push_geometry_if_landed(self, now_s: float, out: Step) -> None:
        """Stock PX4, once landed and disarmed after a flight with the arms still: the allocator's geometry."""
        s = self.last_flight
        if not (self.push_geometry_on_land and self._flown and s is not None and not s.armed) or self.moving:
            return
        self._flown = False
        est = self.basis or self.last_good
        payload = self.payload_of(est) if est is not None else None
        values = allocator_geometry(self.spec, np.asarray(self.theta_meas_rad), payload)
        out.push = {**(out.push or {}), **values}
        out.final = True
        what = (
            "no payload"
            if payload is None
            else f"{payload.mass_kg:.3f} kg at ({payload.pos_body_m[0]:+.3f}, {payload.pos_body_m[1]:+.3f}) m"
        )
        out.log.append(
            f"landed and disarmed: handing the allocator the geometry of the arms as they are, with {what} "
            "(CA_ROTORn_PX/PY; stock PX4 takes it while disarmed, so the next take-off flies it)"
        )

    def _check_faults(self, now_s: float, out: Step) -> bool:
        if not self.faulted_arms or self.mode not in MORPHING_MODES:
            return False
        if self.goal_rad is not None and self.goal_rad == self.theta_meas_rad and not self._arrived_pending:
            return False  # already holding
        arms = ", ".join(str(a) for a in self.faulted_arms)
        out.hold = True
        self.goal_rad = self.theta_meas_rad
        self._arrived_pending = False
        out.decision = self._record(
            now_s, False, f"servo of arm {arms} faulted: holding the morphology that is there", None, 0.0
        )
        out.log.append(f"arm servo fault (arm {arms}): holding the arms at the measured angles")
        return True

    def _take_estimate(self, now_s: float, out: Step) -> None:
        if self.estimator.accepted == self._accepted_seen:
            return  # no new hover samples: nothing new to say
        self._accepted_seen = self.estimator.accepted
        est = self.estimator.estimate(now_s)
        if est is None:
            return
        restarted = self.estimator.restarts != self._restarts_seen
        self._restarts_seen = self.estimator.restarts
        if est.usable and self.last_good is not None and not restarted:
            jump = abs(est.estimate.mass_kg - self.last_good.estimate.mass_kg)
            if jump > self.policy.diverge_mass_kg:
                est = dataclasses.replace(est, valid=False, note=f"diverged by {jump:.2f} kg from the last good")
        out.estimate = est
        if est.usable:
            self.last_good = est
            self.history.append(est)
        elif est.confident:
            out.log.append(f"estimate not used: {est.note}; keeping the last good one")

    def payload_of(self, est: WindowEstimate) -> Payload | None:
        e = est.estimate
        if e.payload_mass_kg < self.policy.min_payload_kg:
            return None
        return Payload(float(e.payload_mass_kg), (float(e.payload_pos_body_m[0]), float(e.payload_pos_body_m[1])))

    def _decide(self, now_s: float, est: WindowEstimate, out: Step) -> None:
        if self.moving or self._arrived_pending or not self._calm():
            return
        p = self.policy
        if self._settled_within_noise(est):
            # the arms are at the optimum of a basis this estimate is within the noise of: the optimum
            # for it is within the noise too, and near an optimum the power is flat (second order in
            # the angles), so no saving of 0.5 % can come of it: no solve (docs/companion.md)
            why = "held: estimate within its noise (at the basis's optimum, not re-solved)"
            out.decision = self._record(now_s, False, why, self._result, 0.0)
            return
        payload = self.payload_of(est)
        try:
            result = self._solve(payload or Payload.none())
        except BenchError as exc:
            out.log.append(f"no morphology for the estimated payload: {exc}; holding")
            return
        here = evaluate(self.spec, np.asarray(self.theta_meas_rad), payload)
        saving_w = float(here.power_w) - float(result.figures.power_w)
        reason = self._why_move(est, saving_w, float(here.power_w))
        goal = tuple(float(t) for t in result.theta_rad)
        there = max(abs(a - b) for a, b in zip(goal, self.theta_meas_rad, strict=True)) < p.arrived_tol_rad
        if not reason or there:
            if reason or self.basis is None:
                self.basis, self._result = est, result  # the model pushed follows the new estimate
            why_not = "already at the optimum for this estimate" if there else "estimate within its noise"
            out.decision = self._record(now_s, False, f"held: {why_not}", result, saving_w)
            return
        self.basis = est
        self._result = result
        self.goal_rad = goal
        self._arrived_pending = True
        if self.estimator_kind == "hover":  # eq (11)-(14) need still arms; the whole balance does not
            self.estimator.reset()
        out.move_rad = goal
        if self.firmware == "stock":
            reason = f"{reason} ({ARMED_GEOMETRY_NOTE})"
        out.decision = self._record(now_s, True, reason, result, saving_w)

    def _solve(self, payload: Payload) -> MorphologyResult:
        """The morphology for ``payload`` from the chosen solver, continuing from its previous answer."""
        if self.solver == "paper":  # eq (10): a few steps in time from its last iterate (X at first)
            result = optimal_morphology(
                self.spec, payload, method="paper", warm_start=self._iterate_rad, max_iter=self.policy.paper_steps
            )
            self._iterate_rad = np.asarray(result.theta_rad)  # the iteration goes on whether or not the arms move
            return result
        warm = None if self._result is None else np.asarray(self._result.theta_rad)
        return optimal_morphology(self.spec, payload, warm_start=warm)

    def _settled_within_noise(self, est: WindowEstimate) -> bool:
        """The exact solver's arms are at the basis's optimum and ``est`` is within its noise of the basis."""
        if self.solver != "exact" or self.basis is None or self._result is None:
            return False  # eq (10)'s iterate takes its steps on every estimate, so it is solved every time
        tol = self.policy.arrived_tol_rad
        at_optimum = all(
            abs(float(a) - b) < tol for a, b in zip(self._result.theta_rad, self.theta_meas_rad, strict=True)
        )
        return at_optimum and not self._estimate_changed(est)

    def _calm(self) -> bool:
        """Whether the vehicle is steady enough for the arms to start moving (:class:`Policy`)."""
        s = self.last_flight
        if s is None:
            return False
        p = self.policy
        return s.tilt_rad <= p.move_tilt_max_rad and max(abs(w) for w in s.rates_body_rad_s) <= p.move_rate_max_rad_s

    def _why_move(self, est: WindowEstimate, saving_w: float, power_here_w: float) -> str:
        p = self.policy
        if self.basis is None:
            return "first estimate"
        changed = self._estimate_changed(est)
        if changed:
            return changed
        if power_here_w > 0 and saving_w / power_here_w >= p.min_saving_rel:
            return f"predicted saving {saving_w:.2f} W ({100 * saving_w / power_here_w:.1f} %)"
        return ""

    def _estimate_changed(self, est: WindowEstimate) -> str:
        """Why ``est`` differs from the basis beyond the noise (mass, then CoG), or ""."""
        p = self.policy
        b = self.basis
        assert b is not None
        dm = abs(est.estimate.mass_kg - b.estimate.mass_kg)
        dc = float(np.linalg.norm(np.asarray(est.estimate.cog_body_m[:2]) - np.asarray(b.estimate.cog_body_m[:2])))
        m_noise = max(p.min_mass_change_kg, p.noise_sigmas * math.hypot(est.mass_sigma_kg, b.mass_sigma_kg))
        c_noise = max(p.min_cog_change_m, p.noise_sigmas * math.hypot(est.cog_sigma_m, b.cog_sigma_m))
        if dm > m_noise:
            return f"estimate changed: mass by {dm:.3f} kg > noise {m_noise:.3f} kg"
        if dc > c_noise:
            return f"estimate changed: CoG by {1000 * dc:.1f} mm > noise {1000 * c_noise:.1f} mm"
        return ""

    def _push(self, now_s: float, out: Step, *, force: bool) -> None:
        """Keep the flight controller's model equal to the measured arms and the estimate."""
        est = self.basis or self.last_good
        if est is None:
            return
        theta = np.asarray(self.theta_meas_rad)
        arrived = self._arrived_pending and self._at_goal()
        if not (arrived or force or now_s >= self._next_push_s):
            return
        if self.mode == "morph":  # the controller keeps its nominal model: nothing to push
            if arrived or force:
                self._arrived_pending = False
            return
        payload = self.payload_of(est)
        key = (self.theta_meas_rad, payload)
        if self._params_key != key:  # eq (13) again only when the arms or the payload moved
            self._params_key, self._params_values = key, controller_params(self.spec, theta, payload)
        values = dict(self._params_values)
        if arrived or force:
            self._arrived_pending = False
            out.final = True
            out.push = values
            self._next_push_s = now_s + self.policy.push_period_s
            return
        changed = {k: v for k, v in values.items() if k not in self._sent or abs(v - self._sent[k]) > _tolerance(k)}
        if changed:
            out.push = changed
            self._next_push_s = now_s + self.policy.push_period_s

    def _at_goal(self) -> bool:
        if self.goal_rad is None or self.moving:
            return False
        tol = self.policy.arrived_tol_rad
        return all(abs(a - b) <= tol for a, b in zip(self.goal_rad, self.theta_meas_rad, strict=True))

    def _record(
        self, now_s: float, move: bool, reason: str, result: MorphologyResult | None, saving_w: float
    ) -> Decision:
        theta = tuple(float(t) for t in result.theta_rad) if result is not None else self.theta_meas_rad
        d = Decision(now_s, move, reason, theta, self.theta_meas_rad, result, saving_w)
        self.decisions.append(d)
        return d
