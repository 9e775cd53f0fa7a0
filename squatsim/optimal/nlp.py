"""The reference optimal-control solver: the optimum of the squat-to-stand task, by IPOPT.

For a given omega, body and start state it finds the normalised torques that maximise the env's
own return, with CasADi and IPOPT on the env's own discrete dynamics: the torque held for each
20 ms control step, the simulator's ten 2 ms semi-implicit Euler substeps a step with the push
recomputed every substep (:mod:`squatsim.physics.dynamics`, checked against MuJoCo), and the joint
angles at every substep the NLP's variables (semi-implicit Euler makes the velocities their
differences). The running reward of each step is the
task's (:class:`~squatsim.physics.task.TaskConfig`) on the state after the step, the last step
earns the
success reward, and the same joint ranges, head rule, foot support and success rule are
constraints. So :func:`replay` of a solution in the real simulator reproduces it open loop, and
the env's return equals the solver's objective.

The number of steps is an integer, so the final time is found by a search over it: each
candidate is solved warm-started from its neighbour, a parabola through a bracket of step counts
jumps close to the best one, and the best return wins (docs/deviations.md O2: how a warm solve
predicts its step count, and why a cold solve stops early and is polished if it wins). The
solver keeps small margins inside the support, friction, load and joint-range limits
(``OptimalConfig``), so that the simulator's own clipping of the MTP torque never acts on a
solution. The substep's equations are compiled to C once per body and options where a C
compiler is found (CasADi's jit; ``SQUATSIM_OPTIMAL_JIT=0`` turns it off): the same arithmetic,
evaluated about 4x faster; the libraries are kept for the next process
(:mod:`squatsim.optimal.compile_cache`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time as _time
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.interpolate import CubicHermiteSpline

from plumbing.files import atomic_file
from squatsim.optimal.compile_cache import cached_compiler
from squatsim.physics.batch import DEFAULT_START_HIP, DEFAULT_START_KNEE, SquatBatch, StartConfig
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.dynamics import (
    GRAVITY,
    chain_terms,
    horizontal_reaction,
    vertical_reaction,
)
from squatsim.physics.model import TIMESTEP, com_position, squat_pose, standing_com_height
from squatsim.physics.task import SUCCESS, TERMINATION_REASONS, SquatTask, TaskConfig

FRAME_SKIP = 10
CONTROL_DT = TIMESTEP * FRAME_SKIP
_EFFORT_EPS = 1e-3  # smooths |u| at u = 0 (effort_power 1 only)
#: IPOPT's tolerance for the parabola search's cold solves: from the smooth guess they reach the
#: return to 1e-4 in about a third of the iterations 1e-6 takes; one that wins is solved again
ROUGH_TOL = 1e-4
#: the parabola search's first probes from a cold solve, steps to each side (O2)
COLD_STRIDE = 4
#: IPOPT's iterations for a backed-off solve from a neighbouring solution (O8)
BACKOFF_MAX_ITER = 400


@dataclass(frozen=True)
class OptimalConfig:
    """The physics options of the env the solution is for, the solver's margins and settings."""

    support: str = "foot"
    perturbation_gain: float = 30.0
    backward_push: bool = True
    friction: float | None = None
    support_margin: float = 0.2  # fraction of the heel and toe lever the solver leaves unused
    min_load: float = 0.2  # fraction of body weight the solver keeps on the feet
    friction_margin: float = 0.1
    range_margin: float = 0.05  # rad kept from each end of a joint range
    initial_steps: int = 90
    #: a what-if bound on the COM's lean ahead of the MTP after every step (m; None: none),
    #: for measuring what the lean is worth (docs/results.md), not a rule of the task
    max_com_x: float | None = None
    #: how the number of steps is found (O2): "parabola" brackets the best step count, jumps
    #: to the vertex of the parabola through the bracket and walks on in strides of 1;
    #: "pattern" is the pattern search in strides of 8, 4, 2, 1 (the benchmark's baseline)
    search: str = "parabola"
    #: the search re-seeds already tried step counts from each new best (O2); False tries each
    #: step count once
    reseed: bool = True
    tol: float = 1e-6
    max_iter: int = 600
    #: the least weight the NLP puts on the effort: an omega below it is charged as if it were
    #: it (O13). At omega 0 the objective has no cost on the torques, which then enter only
    #: through the dynamics and their bounds, and IPOPT needs hundreds of iterations; a small
    #: weight makes the problem curved in them. The return the solution reports is the task's
    #: own (without it), and it is at most ``effort_floor`` x the effort of the rise below the
    #: optimum's. 0: none (every set made before it)
    effort_floor: float = 0.0

    def __post_init__(self) -> None:
        if self.support not in ("foot", "thesis"):
            raise ValueError(f"optimal: support must be 'foot' or 'thesis', got {self.support!r}")
        if self.search not in ("parabola", "pattern"):
            raise ValueError(f"optimal: search must be 'parabola' or 'pattern', got "
                             f"{self.search!r}")
        if not (isinstance(self.effort_floor, (int, float)) and 0 <= self.effort_floor <= 0.1):
            raise ValueError(f"optimal: effort_floor must be a number in [0, 0.1], got "
                             f"{self.effort_floor!r}")
        if not 10 <= self.initial_steps <= 1000:
            raise ValueError(f"optimal: initial_steps must be in [10, 1000], got "
                             f"{self.initial_steps}")

    def env_kwargs(self) -> dict:
        """The simulator options this solution is optimal for (the margins are the solver's)."""
        return {"support": self.support, "perturbation_gain": self.perturbation_gain,
                "backward_push": self.backward_push,
                "friction": self.friction if self.support == "foot" else None}


@dataclass(frozen=True)
class OptimalSolution:
    """One optimal rise at the env's control steps: ``K + 1`` states and ``K`` torques.

    ``predicted_return`` is the env's return of these torques: the solver's objective, less
    the effort floor's charge where there is one (:attr:`OptimalConfig.effort_floor`).
    """

    omega: float
    q: np.ndarray  # (K+1, 3) rad
    qd: np.ndarray  # (K+1, 3) rad/s
    action: np.ndarray  # (K, 3) normalised torques in [-1, 1]
    predicted_return: float
    converged: bool
    status: str
    iterations: int
    solve_seconds: float
    raw: np.ndarray = field(repr=False)  # the NLP's decision vector (for warm starts)
    rough: bool = False  # solved to ROUGH_TOL only (a cold start of the parabola search)

    @property
    def steps(self) -> int:
        return len(self.action)

    def beats(self, other: OptimalSolution) -> bool:
        """Whether this solution is the better of the two (converged first, then return)."""
        return _better(self, other)

    @property
    def duration(self) -> float:
        return self.steps * CONTROL_DT

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.steps + 1) * CONTROL_DT


@dataclass(frozen=True)
class BackOff:
    """How far inside each limit a nominal rise must keep, per control step, so that a noisy
    execution of it stays inside (the constraints "backed off", Van Wouwe et al. 2022).

    Rows are control steps of a rise of ``len(load)`` steps; :meth:`at` stretches them to
    another step count (on normalised time). ``support`` (K, 3): N m of MTP torque from the heel
    and toe edges of the COP and N of vertical load, after the solver's own margins; ``torque``
    (K, 3): normalised torque kept from each limit; ``joints`` (K, 3): rad kept from each end of
    a joint's range, on the state after the step; ``finish`` (2,): m of COM height above, and
    m/s of COM speed below, the success test's thresholds after the last step.
    """

    support: np.ndarray
    torque: np.ndarray
    joints: np.ndarray
    finish: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        k = len(self.support)
        for name in ("support", "torque", "joints"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (k, 3) or not np.isfinite(value).all() or (value < 0).any():
                raise ValueError(f"back-off: {name} must be ({k}, 3) finite numbers >= 0, got "
                                 f"shape {value.shape}")
            object.__setattr__(self, name, value)
        finish = np.asarray(self.finish, dtype=float)
        if finish.shape != (2,) or not np.isfinite(finish).all() or (finish < 0).any():
            raise ValueError(f"back-off: finish must be 2 finite numbers >= 0, got {finish!r}")
        object.__setattr__(self, "finish", finish)

    @property
    def steps(self) -> int:
        return len(self.support)

    @classmethod
    def zero(cls, steps: int) -> BackOff:
        return cls(*(np.zeros((steps, 3)) for _ in range(3)))

    def at(self, steps: int) -> BackOff:
        """The same back-offs on ``steps`` control steps (linear on normalised time)."""
        if steps == self.steps:
            return self
        src = (np.arange(self.steps) + 0.5) / self.steps
        dst = (np.arange(steps) + 0.5) / steps

        def stretch(a: np.ndarray) -> np.ndarray:
            return np.column_stack([np.interp(dst, src, a[:, j]) for j in range(a.shape[1])])

        return BackOff(stretch(self.support), stretch(self.torque), stretch(self.joints),
                       self.finish)

    def params(self) -> np.ndarray:
        """The NLP's parameters: the support back-offs (heel, toe, load; each per step), then
        the finish's (height, speed)."""
        return np.concatenate([self.support.T.ravel(), self.finish])


def start_state(body: BodyModel = REFERENCE_BODY, knee: float = float(DEFAULT_START_KNEE),
                hip: float = float(DEFAULT_START_HIP)) -> np.ndarray:
    """The env's noise-free start: the full squat with the COM over the MTP, at rest (6,)."""
    return np.concatenate([squat_pose(body, knee, hip), np.zeros(3)])


#: :func:`push_lean_steps`'s two constants, fitted to the noisy reference's step counts at its
#: middle omega (42, 68 and 91 steps at push gains 10, 20 and 30; docs/results.md): the time a
#: rise takes to start and to stop (s), and the COM's lean ahead of the MTP that holds the push (m)
RISE_START_STOP, PUSH_LEAN = 0.35, 0.5


def push_lean_steps(body: BodyModel = REFERENCE_BODY, perturbation_gain: float = 30.0) -> int:
    """A first guess of the optimum's step count from the problem (``initial_steps="auto"`` of
    the CLI): a rise whose backward push ``gain m ydot`` is balanced about the MTP by gravity at
    a lean of :data:`PUSH_LEAN`, ``ydot = g lean / (gain y)`` at the COM's mean height y, takes
    the height to stand over that speed, plus :data:`RISE_START_STOP`. The push sets how fast a
    rise can go; the fixed first guess of 90 steps fits only a gain of 30."""
    low = float(com_position(body, start_state(body)[:3])[1])
    high = standing_com_height(body)
    rise = RISE_START_STOP + (high - low) * perturbation_gain * (low + high) / 2 / (
        GRAVITY * PUSH_LEAN)
    return int(np.clip(round(rise / CONTROL_DT), 10, 399))


class OptimalSolver:
    """The optimal-control problem of one body and task; :meth:`solve` for each omega and start.

    >>> solver = OptimalSolver(REFERENCE_BODY, TaskConfig())   # doctest: +SKIP
    >>> sol = solver.solve(0.5)                                 # doctest: +SKIP
    >>> sol.duration, sol.predicted_return                      # doctest: +SKIP
    """

    def __init__(self, body: BodyModel = REFERENCE_BODY, task: TaskConfig = TaskConfig(),
                 config: OptimalConfig = OptimalConfig()) -> None:
        self.body, self.task, self.config = body, replace(task, omega=0.5), config
        self.last: OptimalSolution | None = None  # where the next solve starts
        self._steps_at: dict[bytes, dict[float, int]] = {}  # start -> omega -> optimal steps

    def solve(self, omega: float, start: np.ndarray | None = None,
              warm_start: OptimalSolution | None = None,
              backoff: BackOff | None = None, fail_fast: bool = False) -> OptimalSolution:
        """The optimum at ``omega`` from ``start`` (q, qd; default :func:`start_state`), with
        its limits tightened by ``backoff`` (stretched to each step count tried) if given;
        ``fail_fast``: no search when the first step count tried fails to converge (for a
        caller with a fallback: the counts around a failed one mostly fail too, each at the
        iteration limit)."""
        if not (isinstance(omega, (int, float)) and 0.0 <= float(omega) <= 1.0):
            raise ValueError(f"omega must be a number in [0, 1], got {omega!r}")
        x0 = start_state(self.body) if start is None else np.asarray(start, dtype=float)
        if x0.shape != (6,) or not np.isfinite(x0).all():
            raise ValueError(f"start must be 6 finite numbers (q, qd), got {x0!r}")
        guess = warm_start or self.last
        max_steps = int(round(self.task.time_limit / CONTROL_DT)) - 1
        parabola = self.config.search == "parabola"
        steps = self.config.initial_steps if guess is None else (
            self._predicted_steps(float(omega), x0, guess.steps, max_steps) if parabola
            else guess.steps)
        # step count -> (the best it was tried from, whether that seed was one of this solve's
        # own solutions: re-seeding guards against a seed from another omega or start)
        tried: dict[int, tuple[int, bool]] = {}
        own: list[OptimalSolution] = []  # this solve's solutions
        generation = 0  # counts the bests so far

        def may_try(k: int) -> bool:  # without re-seeding, a step count is tried once
            if k not in tried:
                return True
            gen, own_seed = tried[k]
            return self.config.reseed and gen != generation and not (own_seed and parabola)

        def attempt(k: int, seed: OptimalSolution | None) -> OptimalSolution:
            tried[k] = generation, any(seed is o for o in own)
            sol = self._solve_steps(k, float(omega), x0, seed, backoff)
            own.append(sol)
            return sol

        best = attempt(steps, guess)
        if fail_fast and not best.converged:
            return best
        if parabola:
            best = self._bracket(best, COLD_STRIDE if guess is None else 1, attempt, max_steps)
            strides = (1,)
        else:
            strides = (8, 4, 2, 1) if guess is None else (2, 1)
        # pattern search on the step count: each new best seeds its neighbours again, those
        # already tried included: at one step count a seed from another omega can land on a
        # worse local optimum than a seed from the next step count (docs/deviations.md O2)
        for stride in strides:
            improved = True
            while improved:
                improved = False
                for k in (best.steps + stride, best.steps - stride):
                    if 10 <= k <= max_steps and may_try(k):
                        cand = attempt(k, best)
                        if _better(cand, best):
                            best, improved, generation = cand, True, generation + 1
                            break
        if best.rough:  # a cold solve won: to the full tolerance, from itself
            nlp = _problem(self.body, self.task, self.config, best.steps)
            fine = nlp.run(nlp.resample(best, x0), float(omega), x0, warm=True, backoff=backoff)
            best = fine if fine.converged else best
        if best.converged:
            self.last = best
            self._steps_at.setdefault(x0.tobytes(), {})[float(omega)] = best.steps
        return best

    def solve_at(self, steps: int, omega: float, warm_start: OptimalSolution,
                 start: np.ndarray | None = None,
                 backoff: BackOff | None = None) -> OptimalSolution:
        """The optimum at ``omega`` with ``steps`` control steps (no search over the count),
        from ``warm_start``, with ``backoff`` if given."""
        x0 = start_state(self.body) if start is None else np.asarray(start, dtype=float)
        sol = self._solve_steps(int(steps), float(omega), x0, warm_start, backoff)
        if sol.converged:
            self.last = sol
        return sol

    def solve_grid(self, omegas, start: np.ndarray | None = None) -> list[OptimalSolution]:
        """The optimum at each of ``omegas`` (in their order) from one start: the middle omega
        first, then outwards both ways, each solve warm from its neighbour."""
        order = sorted(float(w) for w in omegas)
        if not order:
            raise ValueError("solve_grid: give at least one omega")
        mid = len(order) // 2
        done = {order[mid]: self.solve(order[mid], start)}
        for w in order[mid + 1:]:
            done[w] = self.solve(w, start)
        self.last = done[order[mid]]
        for w in order[:mid][::-1]:
            done[w] = self.solve(w, start)
        return [done[float(w)] for w in omegas]

    def _predicted_steps(self, omega: float, x0: np.ndarray, steps: int, max_steps: int) -> int:
        """The step count the optimum at ``omega`` is likely to have: the line through the
        optima at the two nearest omegas solved from this start, at most 8 steps from the warm
        start's ``steps``; ``steps`` itself before two are known."""
        seen = self._steps_at.get(x0.tobytes(), {})
        near = sorted(seen, key=lambda w: abs(w - omega))[:2]
        if len(near) < 2:
            return steps
        (w1, k1), (w2, k2) = ((w, seen[w]) for w in near)
        k = k1 + (k2 - k1) * (omega - w1) / (w2 - w1)
        return int(np.clip(round(k), max(10, steps - 8), min(max_steps, steps + 8)))

    @staticmethod
    def _bracket(best: OptimalSolution, h: int, attempt, max_steps: int) -> OptimalSolution:
        """The return is smooth in the step count near its best: probe ``h`` steps to each
        side of the best so far, doubling the stride (up to 8) while the best moves the same way
        (far probes from a poor seed fail to converge), until
        the best has a tried step count on both sides; then try the vertex of the parabola
        through it and its nearest converged neighbours."""
        found = {best.steps: best}
        stride = {-1: h, 1: h}
        while True:
            b = best.steps
            open_sides = [d for d in (-1, 1) if not any((k - b) * d > 0 for k in found)
                          and 10 <= b + d * stride[d] <= max_steps]
            if not open_sides:
                break
            for d in open_sides:
                cand = found[b + d * stride[d]] = attempt(b + d * stride[d], best)
                if _better(cand, best):
                    best, stride[d] = cand, min(2 * stride[d], max(h, 8))
                    break
        b = best.steps  # the parabola through converged solutions only: a failed probe's
        left = [k for k, s in found.items() if k < b and s.converged]  # return is no sample
        right = [k for k, s in found.items() if k > b and s.converged]
        if left and right and best.converged:
            x = np.array([max(left), b, min(right)], dtype=float)
            y = np.array([found[int(k)].predicted_return for k in x])
            # vertex of the parabola through three unequally spaced points
            num = (x[1] - x[0]) ** 2 * (y[1] - y[2]) - (x[1] - x[2]) ** 2 * (y[1] - y[0])
            den = (x[1] - x[0]) * (y[1] - y[2]) - (x[1] - x[2]) * (y[1] - y[0])
            k = int(round(x[1] - 0.5 * num / den)) if den != 0 else b
            if k not in found and 10 <= k <= max_steps:
                cand = attempt(k, best)
                best = cand if _better(cand, best) else best
        return best

    def _solve_steps(self, steps: int, omega: float, x0: np.ndarray,
                     seed: OptimalSolution | None,
                     backoff: BackOff | None = None) -> OptimalSolution:
        nlp = _problem(self.body, self.task, self.config, steps)
        # a cold start knows no back-off: with one, only the seed is tried
        cold = [] if backoff is not None and seed is not None else [
            (nlp.initial_guess(x0), False)]
        inits = ([(nlp.resample(seed, x0), True)] if seed is not None else []) + cold
        rough = self.config.search == "parabola"
        best = None
        for init, warm in inits:
            sol = nlp.run(init, omega, x0, warm, rough=rough and not warm, backoff=backoff)
            if best is None or _better(sol, best):
                best = sol
            if sol.converged:
                break
        return best


#: omegas whose cold solutions (noise-free start) seed :class:`AnchoredSolver`'s solves
ANCHOR_OMEGAS = (0.1, 0.3, 0.5, 0.7, 0.9)


class AnchoredSolver:
    """Each solve from two starts, the better kept: the warm chain (the last solution) and the
    nearest anchor, a cold solution from the noise-free start at one of ``anchors``.

    A local method can stay in a worse family of optima along a chain of omegas or starts
    (docs/results.md); the anchors put every solve within reach of the same families. Anchors
    are solved when first needed, once each."""

    def __init__(self, body: BodyModel = REFERENCE_BODY, task: TaskConfig = TaskConfig(),
                 config: OptimalConfig = OptimalConfig(),
                 anchors: tuple[float, ...] = ANCHOR_OMEGAS, log=None,
                 cache: str | Path | None = None) -> None:
        if not anchors:
            raise ValueError("optimal: give at least one anchor omega")
        self.anchor_omegas = tuple(float(w) for w in anchors)
        self.body, self.task, self.config, self.log = body, task, config, log
        self.cache = None if cache is None else Path(cache)  # anchors on disk, shared by shards
        self.chain = OptimalSolver(body, task, config)
        self.anchors: dict[float, OptimalSolution] = {}
        self.last_won = ""  # "chain" or "anchor <omega>", for the records
        self.last_tries: dict[str, float] = {}  # the return each start reached

    def anchor(self, omega: float) -> OptimalSolution:
        """The cold solution at the anchor nearest to ``omega``."""
        near = min(self.anchor_omegas, key=lambda w: abs(w - omega))
        path = None if self.cache is None else self.cache / f"anchor_{near:.6f}.npz"
        if near not in self.anchors and path is not None and path.exists():
            self.anchors[near] = load_solution(path)
        if near not in self.anchors:
            self.anchors[near] = OptimalSolver(self.body, self.task, self.config).solve(near)
            if path is not None:
                save_solution(self.anchors[near], path)
            if self.log:
                self.log(f"anchor omega {near}: {self.anchors[near].steps} steps, return "
                         f"{self.anchors[near].predicted_return:.3f}")
        return self.anchors[near]

    def solve(self, omega: float, start: np.ndarray | None = None) -> OptimalSolution:
        """The better of the chain's and the nearest anchor's optimum at ``omega``."""
        seed = self.anchor(omega)
        tries = {}
        if self.chain.last is not None:
            tries["chain"] = self.chain.solve(omega, start=start)
        tries[f"anchor {seed.omega}"] = OptimalSolver(self.body, self.task, self.config).solve(
            omega, start=start, warm_start=seed)
        self.last_won, best = next(iter(tries.items()))  # the chain wins a tie
        for name, sol in tries.items():
            if sol.beats(best):
                self.last_won, best = name, sol
        self.last_tries = {k: v.predicted_return for k, v in tries.items()}
        self.chain.last = best if best.converged else self.chain.last
        return best


def save_solution(sol: OptimalSolution, path: Path) -> None:
    """Write ``sol`` to ``path`` (npz) atomically, without the NLP's decision vector (a warm
    start needs only the states and torques)."""
    with atomic_file(path, "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in vars(replace(sol, raw=np.zeros(0))).items()})


def load_solution(path: Path) -> OptimalSolution:
    """The solution :func:`save_solution` wrote."""
    with np.load(path) as f:
        fields = {k: f[k] for k in f.files}
    return OptimalSolution(**{k: v if v.ndim else v.item() for k, v in fields.items()})


def _better(a: OptimalSolution, b: OptimalSolution) -> bool:
    if a.converged != b.converged:
        return a.converged
    return a.predicted_return > b.predicted_return + 1e-9


@lru_cache(maxsize=64)
def _problem(body: BodyModel, task: TaskConfig, config: OptimalConfig, steps: int) -> _Shooting:
    return _Shooting(body, task, config, steps)


@lru_cache(maxsize=16)
def _step_functions(body: BodyModel, config: OptimalConfig) -> tuple[ca.Function, ca.Function]:
    """One 2 ms substep of the simulator (its equations of motion and support limits, from the
    state, accelerations and torque) and the COM and head at a state; compiled where a C
    compiler is found (:func:`_compiled`), built once for all step counts."""
    limits = np.array(body.torque_limits)
    weight = sum(s.mass for s in body.segments) * GRAVITY
    # one 2 ms substep of the simulator, from the state and the next velocity: semi-implicit
    # Euler's accelerations are the velocity's change over the substep, tied to the state by
    # the equations of motion
    q, qd, qd_next, u = (ca.SX.sym(name, 3) for name in ("q", "qd", "qd_next", "u"))
    qdd = (qd_next - qd) / TIMESTEP
    tau = u * limits
    terms = chain_terms(body, [q[i] for i in range(3)], [qd[i] for i in range(3)],
                        config.perturbation_gain, backward_only=config.backward_push,
                        sin=ca.sin, cos=ca.cos, sqrt=ca.sqrt)
    mass = ca.vertcat(*[ca.horzcat(*row) for row in terms.mass_matrix])
    outputs = [ca.mtimes(mass, qdd) - tau - ca.vertcat(*terms.bias)]
    if config.support == "foot":
        fz = vertical_reaction(terms, body, [qdd[i] for i in range(3)])
        keep = 1.0 - config.support_margin
        limits_g = [-keep * body.heel_x * fz - tau[0], tau[0] + keep * body.toe_x * fz,
                    fz - config.min_load * weight]
        if config.friction is not None:
            fx = horizontal_reaction(terms, body, [qdd[i] for i in range(3)])
            mu = config.friction * (1.0 - config.friction_margin)
            limits_g += [mu * fz - fx, mu * fz + fx]
        outputs.append(ca.vertcat(*limits_g))
    substep = _compiled("substep", [q, qd, qd_next, u], outputs)
    view = ca.Function("view", [q, qd], [ca.vertcat(*terms.com), ca.vertcat(*terms.com_vel),
                                        terms.head_z])
    return substep, view


def forget_built() -> None:
    """Drop the built step functions and NLPs: the next solve builds (and compiles, or takes
    from the compiler cache) them again, as a new process does (for timing)."""
    _step_functions.cache_clear()
    _problem.cache_clear()


def _compiled(name: str, inputs: list, outputs: list) -> ca.Function:
    """``ca.Function(name, inputs, outputs)`` as C code that CasADi's jit compiles, derivatives
    too: about 4x faster to evaluate, the same arithmetic. Each library is compiled once per
    machine and kept (:mod:`squatsim.optimal.compile_cache`, ``SQUATSIM_JIT_CACHE``). Without a
    compiler (``gcc`` or ``cc``), with ``SQUATSIM_OPTIMAL_JIT=0``, or if compiling fails, the
    function interpreted."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is not None and os.environ.get("SQUATSIM_OPTIMAL_JIT", "1") != "0":
        try:
            # the C file and library in the temporary folder, removed with the function
            return ca.Function(name, inputs, outputs, {
                "jit": True, "compiler": "shell", "jit_cleanup": True, "jit_name": name,
                "jit_options": {"compiler": cached_compiler(compiler), "flags": ["-O1"],
                                "verbose": False,
                                "directory": tempfile.gettempdir()}})
        except RuntimeError:
            pass
    return ca.Function(name, inputs, outputs)


class _Shooting:
    """The NLP for a fixed number of control steps (see the module docstring)."""

    def __init__(self, body: BodyModel, task: TaskConfig, config: OptimalConfig,
                 steps: int) -> None:
        self.body, self.task, self.config, self.k = body, task, config, steps
        rules = SquatTask(task, body)
        h_stand = standing_com_height(body)
        substep, view = _step_functions(body, config)

        # decision vector: the positions at every substep (3 each, the start's included),
        # then per control step [u (3), safety shortfall after the step (1)]; semi-implicit
        # Euler makes each velocity the positions' difference over its substep and each
        # acceleration the velocities' (deviation O1)
        n_sub = steps * FRAME_SKIP
        n_q = 3 * (n_sub + 1)
        w = ca.MX.sym("w", n_q + 4 * steps)
        # omega, x0 (6), then the support's back-offs per control step (heel, toe: N m of MTP
        # torque; load: N), zero for the deterministic optimum (see :class:`BackOff`)
        p = ca.MX.sym("p", 7 + 3 * steps + 2)
        omega = p[0]
        Q = ca.reshape(w[:n_q], 3, n_sub + 1)
        QD = ca.horzcat(p[4:7], (Q[:, 1:] - Q[:, :-1]) / TIMESTEP)
        controls = ca.reshape(w[n_q:], 4, steps)
        U, S = controls[0:3, :], controls[3, :]
        U_sub = ca.repmat(U, FRAME_SKIP, 1)
        U_sub = ca.reshape(U_sub, 3, n_sub)  # each control step's torque for its ten substeps
        # call(): a list of outputs even when there is one (no support limits: support="thesis")
        sub_out = substep.map(n_sub).call([Q[:, :-1], QD[:, :-1], QD[:, 1:], U_sub])
        after = slice(FRAME_SKIP, None, FRAME_SKIP)  # the states after each control step
        com, vel, head = view.map(steps)(Q[:, after], QD[:, after])

        g, lbg, ubg = [], [], []

        def constrain(expr: ca.MX, low: float, high: float) -> None:
            expr = ca.vec(expr)
            g.append(expr)
            lbg.append(np.full(expr.shape[0], low))
            ubg.append(np.full(expr.shape[0], high))

        constrain(Q[:, 0] - p[1:4], 0.0, 0.0)
        constrain(sub_out[0], 0.0, 0.0)
        if config.support == "foot":
            backoff = ca.reshape(p[7:7 + 3 * steps], steps, 3).T  # (3, K): heel, toe, load
            backoff = ca.reshape(ca.repmat(backoff, FRAME_SKIP, 1), 3, n_sub)
            rows = sub_out[1].shape[0]
            constrain(sub_out[1] - ca.vertcat(backoff, ca.MX.zeros(rows - 3, n_sub)),
                      0.0, np.inf)
        constrain(head - task.head_fail_fraction * body.height - 0.01, 0.0, np.inf)
        if config.max_com_x is not None:
            constrain(com[0, :], -np.inf, config.max_com_x)
        # the success test passes after the last step (and, with success_steps > 1, after
        # each of the steps before it in the run of steps it must pass)
        run = slice(max(steps - task.success_steps, 0), steps)
        # the success test's thresholds, backed off by the finish's parameters (the speed's
        # never below a fifth of its threshold)
        rise, slow = p[7 + 3 * steps], p[8 + 3 * steps]
        constrain(com[1, run] - (task.success_height + 1e-3) * h_stand - rise, 0.0, np.inf)
        speed = ca.fmax(0.95 * task.success_speed - slow, 0.2 * task.success_speed)
        constrain(ca.sum1(vel[:, run] ** 2) - speed ** 2, -np.inf, 0.0)

        if task.effort_power == 2.0:
            effort = ca.sum1(U ** 2) / (3.0 * task.effort_scale ** 2)
        else:
            effort = ca.sqrt(ca.sum1(U ** 2) + _EFFORT_EPS ** 2) / (np.sqrt(3) * task.effort_scale)
        h_hat = com[1, :] / h_stand - 1.0
        if task.reward == "cost":
            constrain(S - rules.safety_shortfall(com[0, :], vel[0, :]) / rules.com_x_scale,
                      0.0, np.inf)
            safety = -(1.0 - omega) * S
            h_term = ca.fmin(h_hat, 0.0)
        else:
            safety = (1.0 - omega) * com[0, :] / rules.com_x_scale
            h_term = h_hat
        reward = task.height_weight * h_term - omega * effort + safety
        # every step but the last is running; the last one succeeds (and pays its running
        # cost too with charge_last_step)
        charged = reward if task.charge_last_step else reward[:, :-1]
        objective = -(ca.sum2(charged) + task.success_reward)
        # the effort floor (O13): the effort weight omega lacks below it, charged on the same
        # steps; :meth:`run` reports the task's return without it
        extra = (ca.fmax(config.effort_floor - omega, 0.0)
                 * ca.sum2(effort if task.charge_last_step else effort[:, :-1]))
        self.floor_cost = (ca.Function("floor_cost", [w, p], [extra])
                           if config.effort_floor > 0 else None)
        if self.floor_cost is not None:
            objective = objective + extra

        q_low = rules.q_low + config.range_margin
        q_high = rules.q_high - config.range_margin
        # the env checks the joint ranges after each control step; the substeps between are free
        sub_low = np.full((n_sub + 1, 3), -np.inf)
        sub_high = -sub_low
        sub_low[FRAME_SKIP::FRAME_SKIP], sub_high[FRAME_SKIP::FRAME_SKIP] = q_low, q_high
        self.lbw = np.concatenate([sub_low.ravel(), np.tile([-1.0, -1.0, -1.0, 0.0], steps)])
        self.ubw = np.concatenate([sub_high.ravel(), np.tile([1.0, 1.0, 1.0, np.inf], steps)])
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.n_sub, self.n_q = n_sub, n_q
        problem = {"x": w, "p": p, "f": objective, "g": ca.vertcat(*g)}
        options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                   "ipopt.tol": config.tol, "ipopt.max_iter": config.max_iter,
                   "ipopt.acceptable_tol": 1e-4, "ipopt.acceptable_iter": 10,
                   "ipopt.acceptable_constr_viol_tol": 1e-6,
                   # MUMPS's workspace estimate plus 100 % (IPOPT's default is 1000 %): the
                   # smaller allocation saves the system time of zeroing it each factorization
                   "ipopt.mumps_mem_percent": 100}
        self.problem = problem
        self.settings = {  # each IPOPT solver is built when first used
            "cold": {**options, "ipopt.mu_strategy": "adaptive"},
            "rough": {**options, "ipopt.tol": max(config.tol, ROUGH_TOL),
                      "ipopt.mu_strategy": "adaptive"},
            # from a neighbouring solution: start the barrier small and keep the start point,
            # or IPOPT's default barrier pulls the start away from the optimum it is near
            # (about 40 iterations instead of 50-330 on the omega 0.5 optimum stretched by 1-2
            # steps)
            "warm": {**options, "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-3,
                     "ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                     "ipopt.warm_start_mult_bound_push": 1e-6}}
        # a backed-off re-solve from its neighbour: at omega 0 (no effort cost, flat in the
        # torques) one needs up to 400 iterations; a re-solve still unconverged then is in
        # IPOPT's restoration phase, whose iterations cost ten times more (a back-off too
        # tight to solve; squatsim.optimal.stochastic then takes half of it)
        self.settings["backoff"] = {**self.settings["warm"], "ipopt.max_iter": BACKOFF_MAX_ITER}
        self.solvers: dict[str, ca.Function] = {}

    def solver(self, kind: str) -> ca.Function:
        """The IPOPT solver of ``kind`` ("cold", "rough", "warm" or "backoff"), built on first
        use."""
        if kind not in self.solvers:
            self.solvers[kind] = ca.nlpsol(f"squat_{kind}", "ipopt", self.problem,
                                           self.settings[kind])
        return self.solvers[kind]

    def _pack(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Decision vector from states at the control steps (K+1, 3) and torques (K, 3): the
        positions between by the cubic through the states."""
        src = np.arange(self.k + 1) * FRAME_SKIP * TIMESTEP
        dst = np.arange(self.n_sub + 1) * TIMESTEP
        qs = CubicHermiteSpline(src, q, qd, axis=0)(dst)
        return np.concatenate([qs.ravel(), np.column_stack([u, np.ones(self.k)]).ravel()])

    def initial_guess(self, x0: np.ndarray) -> np.ndarray:
        """A smooth rise in joint space from the start to upright over the steps."""
        s = np.linspace(0.0, 1.0, self.k + 1)
        blend = 3 * s ** 2 - 2 * s ** 3
        t_total = self.k * CONTROL_DT
        q = x0[:3][None, :] * (1 - blend)[:, None]
        qd = -x0[:3][None, :] * (6 * s - 6 * s ** 2)[:, None] / t_total
        u = np.tile([0.1, -0.5, 0.2], (self.k, 1))
        return self._pack(q, qd, u)

    def resample(self, sol: OptimalSolution, x0: np.ndarray) -> np.ndarray:
        """Another solution stretched to this step count (a warm start)."""
        stretch = sol.steps / self.k
        src = np.linspace(0.0, 1.0, sol.steps + 1)
        dst = np.linspace(0.0, 1.0, self.k + 1)
        q = np.column_stack([np.interp(dst, src, sol.q[:, j]) for j in range(3)])
        qd = np.column_stack([np.interp(dst, src, sol.qd[:, j]) for j in range(3)])
        u = np.column_stack([np.interp(dst[:-1], src[:-1], sol.action[:, j]) for j in range(3)])
        q[0], qd[0] = x0[:3], x0[3:]
        return self._pack(q, qd * stretch, u)

    def bounds(self, backoff: BackOff | None) -> tuple[np.ndarray, np.ndarray]:
        """The decision vector's bounds with the torque and joint-range back-offs (stretched to
        this step count)."""
        if backoff is None:
            return self.lbw, self.ubw
        b = backoff.at(self.k)
        low, high = self.lbw.copy(), self.ubw.copy()
        q_low = low[:self.n_q].reshape(self.n_sub + 1, 3)  # views: the positions' bounds
        q_high = high[:self.n_q].reshape(self.n_sub + 1, 3)
        after = slice(FRAME_SKIP, None, FRAME_SKIP)  # the states after each control step
        middle = 0.5 * (q_low[after] + q_high[after])  # a back-off never crosses the middle
        q_low[after] = np.minimum(q_low[after] + b.joints, middle)
        q_high[after] = np.maximum(q_high[after] - b.joints, middle)
        u_low = low[self.n_q:].reshape(self.k, 4)
        u_high = high[self.n_q:].reshape(self.k, 4)
        u_low[:, :3] = np.minimum(-1.0 + b.torque, 0.0)
        u_high[:, :3] = np.maximum(1.0 - b.torque, 0.0)
        return low, high

    def run(self, init: np.ndarray, omega: float, x0: np.ndarray, warm: bool = False,
            rough: bool = False, backoff: BackOff | None = None) -> OptimalSolution:
        kind = "warm" if warm else "rough" if rough else "cold"
        solver = self.solver("backoff" if warm and backoff is not None else kind)
        support = np.zeros(3 * self.k + 2) if backoff is None else backoff.at(self.k).params()
        params = np.concatenate([[omega], x0, support])
        lbw, ubw = self.bounds(backoff)
        if backoff is not None:  # a start outside the tightened bounds, moved onto them
            init = np.clip(init, lbw, ubw)
        start = _time.perf_counter()
        out = solver(x0=init, p=params, lbx=lbw, ubx=ubw, lbg=self.lbg, ubg=self.ubg)
        seconds = _time.perf_counter() - start
        stats = solver.stats()
        raw = np.asarray(out["x"]).ravel()
        qs = raw[:self.n_q].reshape(self.n_sub + 1, 3)
        qds = np.vstack([params[4:7], np.diff(qs, axis=0) / TIMESTEP])
        q, qd = qs[::FRAME_SKIP], qds[::FRAME_SKIP]
        controls = raw[self.n_q:].reshape(self.k, 4)
        status = str(stats["return_status"])
        floor_cost = 0.0 if self.floor_cost is None else float(self.floor_cost(raw, params))
        return OptimalSolution(
            omega=omega, q=q, qd=qd, action=np.clip(controls[:, :3], -1.0, 1.0),
            predicted_return=floor_cost - float(out["f"]),
            converged=status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"),
            status=status, iterations=int(stats["iter_count"]), solve_seconds=seconds, raw=raw,
            rough=rough and not warm)


# -- playing a solution in the simulator -----------------------------------------------------

@dataclass(frozen=True)
class Replay:
    """A solution played in the env: per control step, and the env's own return and outcome."""

    time: np.ndarray
    com: np.ndarray  # (T+1, 2) m
    torque: np.ndarray  # (T+1, 3) N m (the first row is the start, zero)
    episode_return: float
    success: bool
    termination_reason: str


def replay(solution: OptimalSolution, body: BodyModel = REFERENCE_BODY,
           task: TaskConfig | None = None, start: np.ndarray | None = None,
           config: OptimalConfig = OptimalConfig(), *, hold: int = 25,
           kp: float = 300.0, kd: float = 10.0) -> Replay:
    """Play ``solution`` in :class:`~squatsim.physics.batch.SquatBatch` (the env's physics and task)
    from the same start; after its last step the last torque is held for at most ``hold`` steps.

    The solver's transcription is the simulator's own integration, so the torques alone
    reproduce the solution to rounding error (``kp = kd = 0``: open loop). But a body rising
    on its feet is unstable, and rounding errors grow about tenfold every 0.2 s, so each step
    adds a PD feedback (N m/rad, N m s/rad) towards the solution's state at that step; it stays
    as small as the errors it corrects."""
    task = task or TaskConfig(omega=solution.omega)
    batch = SquatBatch(1, task, StartConfig(noise_scale=0.0), body, **config.env_kwargs())
    x0 = start_state(body) if start is None else np.asarray(start, dtype=float)
    batch.sim.set_state(0, x0[:3], x0[3:])
    batch.sim.forward()
    coms, torques, total = [batch.sim.com[0].copy()], [np.zeros(3)], 0.0
    limits = np.array(body.torque_limits)
    code, k = 0, 0
    while code == 0 and k < solution.steps + hold:
        j = min(k, solution.steps)
        error = (kp * (solution.q[j] - batch.sim.qpos[0])
                 + kd * (solution.qd[j] - batch.sim.qvel[0]))
        action = np.clip(solution.action[min(k, solution.steps - 1)] + error / limits, -1, 1)
        reward, codes, info = batch.step(action[None])
        code, k = int(codes[0]), k + 1
        total += float(reward[0])
        coms.append(info["com"][0].copy())
        torques.append(info["torque"][0].copy())
    return Replay(np.arange(k + 1) * CONTROL_DT, np.array(coms), np.array(torques), total,
                  code == SUCCESS, TERMINATION_REASONS[code])
