"""The reference under motor noise: a nominal rise and its feedback, with the limits backed off.

On a noisy body (:class:`~squatsim.physics.noise.MotorNoise`) a controller is a nominal rise plus
feedback on the deviation from it, and what it is worth is its *expected* return. The
deterministic optimum (:mod:`squatsim.optimal.nlp`) rides its limits: it brakes at the end
with the feet barely loaded, so a noisy execution lifts them off the floor. This module finds
the controller of the approximate stochastic optimal control of Van Wouwe, Ting & De Groote
(2022): the nominal rise is re-solved with every limit it could cross backed off by ``kappa``
standard deviations of the closed loop's spread, ``g(x) >= kappa sd(g)``, and the feedback is
the time-varying LQR along it (:mod:`squatsim.optimal.tracking`). Their method collocates the
covariance, linearised, beside the mean; here the spread is measured instead, by Monte Carlo
of the closed loop in the env's own physics with the body's own noise (the constraint's
sample SD per control step, over ``episodes`` seeded rollouts: exact for the nonlinear
dynamics and the clipping, where a linearised covariance is not), and the two are iterated to
a fixed point (``iterations`` re-solves, each warm from the last). Of the iterates, the one
with the best Monte-Carlo mean return on those rollouts is kept; :func:`evaluate` judges it on
other seeds. The feedback gains are the LQR's, not decision variables (deviation O8).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from squatsim.optimal.nlp import BackOff, OptimalConfig, OptimalSolution, OptimalSolver
from squatsim.optimal.tracking import (
    Rollouts,
    TrackingController,
    closed_loop_rollouts,
    tracking_controller,
)
from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.noise import NOISY_BODY, MotorNoise
from squatsim.physics.task import TERMINATION_REASONS, TaskConfig

#: the noisy body of ``squatsim/SquatToStand-v2``
DEFAULT_NOISE = MotorNoise.from_env_kwargs(NOISY_BODY)
#: the most a limit is backed off by: a closed loop that falls spreads without bound, and a
#: back-off past these leaves no feasible rise (normalised torque; rad; fractions of the
#: weight for the load and of the weight times each lever for the heel and toe; m and m/s)
MAX_TORQUE_BACKOFF, MAX_JOINT_BACKOFF = 0.4, 0.2
MAX_SUPPORT_BACKOFF = 0.4
MAX_FINISH_BACKOFF = (0.01, 0.07)
#: the limits a reference can back off (:class:`~squatsim.optimal.nlp.BackOff`'s fields)
LIMITS = ("support", "torque", "joints", "finish")
#: how a backed-off re-solve finds its step count (:attr:`StochasticConfig.resolve`)
RESOLVE_MODES = ("search", "fail-fast", "fixed")


@dataclass(frozen=True)
class StochasticConfig:
    """The body's noise the reference is for, and the back-off iteration's settings."""

    motor_noise: MotorNoise = DEFAULT_NOISE
    start_noise: float = 0.01  # the env's reset noise (rad, rad/s)
    kappa: float = 3.0  # standard deviations each limit is backed off by
    #: other back-offs tried at each omega beside ``kappa`` (each its own iteration from the
    #: same start); of all their iterates the one with the best Monte-Carlo mean return on the
    #: solver's own rollouts is kept (empty: ``kappa`` alone; docs/deviations.md O11)
    kappa_choices: tuple[float, ...] = ()
    iterations: int = 3  # re-solves after the deterministic optimum
    episodes: int = 64  # Monte-Carlo rollouts per iterate (the same seeds for every iterate)
    seed: int = 0
    widen: int = 2  # control steps each back-off is widened by to each side (a step-count
    # change moves the brake by a step or two)
    limits: tuple[str, ...] = LIMITS  # the limits backed off; the others keep the optimum's
    #: how a backed-off re-solve finds its step count: "search" (the solver's search, from the
    #: last iterate's), "fail-fast" (the same search, given up when its first count fails to
    #: converge: the next, smaller share of the back-off is tried instead) or "fixed" (the
    #: last iterate's count; the back-off is widened by ``widen`` steps for a shift of the
    #: brake)
    resolve: str = "search"

    def __post_init__(self) -> None:
        object.__setattr__(self, "kappa_choices", tuple(self.kappa_choices))
        for kappa in (self.kappa, *self.kappa_choices):
            if not (isinstance(kappa, (int, float)) and math.isfinite(kappa)
                    and 0 <= kappa <= 10):
                raise ValueError(f"stochastic: kappa must be in [0, 10], got {kappa!r}")
        if len(set((self.kappa, *self.kappa_choices))) <= len(self.kappa_choices):
            raise ValueError(f"stochastic: kappa_choices must differ from kappa and from each "
                             f"other, got {self.kappa} and {list(self.kappa_choices)}")
        if not (isinstance(self.iterations, int) and 0 <= self.iterations <= 20):
            raise ValueError(f"stochastic: iterations must be an integer in [0, 20], got "
                             f"{self.iterations!r}")
        if not (isinstance(self.episodes, int) and 2 <= self.episodes <= 100_000):
            raise ValueError(f"stochastic: episodes must be an integer >= 2, got "
                             f"{self.episodes!r}")
        if not (isinstance(self.widen, int) and 0 <= self.widen <= 20):
            raise ValueError(f"stochastic: widen must be an integer in [0, 20], got "
                             f"{self.widen!r}")
        if not self.limits or any(name not in LIMITS for name in self.limits):
            raise ValueError(f"stochastic: limits must be some of {', '.join(LIMITS)}, got "
                             f"{self.limits!r}")
        object.__setattr__(self, "limits", tuple(name for name in LIMITS if name in self.limits))
        if self.resolve not in RESOLVE_MODES:
            raise ValueError(f"stochastic: resolve must be one of {', '.join(RESOLVE_MODES)}, "
                             f"got {self.resolve!r}")
        if not self.start_noise >= 0:
            raise ValueError(f"stochastic: start_noise must be >= 0, got {self.start_noise}")

    def record(self) -> dict:
        return {"motor_noise": self.motor_noise.record(), "start_noise": self.start_noise,
                "kappa": self.kappa, "iterations": self.iterations, "episodes": self.episodes,
                "seed": self.seed, "widen": self.widen, "limits": list(self.limits),
                **({} if self.resolve == "search" else {"resolve": self.resolve}),
                **({"kappa_choices": list(self.kappa_choices)} if self.kappa_choices else {})}

    @classmethod
    def from_record(cls, record: dict) -> StochasticConfig:
        """The settings a :meth:`record` describes (one made before ``limits``: all four)."""
        fields = {k: v for k, v in record.items() if k in cls.__dataclass_fields__}
        fields["motor_noise"] = MotorNoise(**record["motor_noise"])
        fields["limits"] = tuple(record.get("limits", LIMITS))
        fields["kappa_choices"] = tuple(record.get("kappa_choices", ()))
        return cls(**fields)


@dataclass(frozen=True)
class StochasticSolution:
    """A nominal rise, its feedback and the back-offs it was solved with; the iterates' record."""

    nominal: OptimalSolution
    controller: TrackingController
    backoff: BackOff
    history: list[dict] = field(default_factory=list)  # per iterate: steps, success, return
    solve_seconds: float = 0.0
    kappa: float | None = None  # the back-off of the iterate kept (None: not recorded)

    @property
    def omega(self) -> float:
        return self.nominal.omega


def spread_backoff(runs: Rollouts, controller: TrackingController, kappa: float,
                   widen: int = 2, body: BodyModel = REFERENCE_BODY,
                   limits: tuple[str, ...] = LIMITS) -> BackOff:
    """``kappa`` sample SDs, per control step of ``controller``'s rise, of what the rollouts
    did near each of ``limits``: the support's slacks, the feedback's torque, the joint angles
    and the COM's height and speed after the last step; each at most its ``MAX_*_BACKOFF`` (the
    limits not named: zero)."""
    steps = len(controller.action)
    k = np.arange(steps)
    state = _padded(runs.state[:, 1:], steps)  # the states after each step
    before = _padded(runs.state[:, :-1], steps)
    error = before - controller.reference[None, :steps]
    feedback = -np.einsum("kij,ekj->eki", controller.gains[k], np.nan_to_num(error))
    feedback[np.isnan(error[..., :3])] = np.nan  # unclipped: room the feedback needs

    def spread(x: np.ndarray) -> np.ndarray:
        count = np.isfinite(x).sum(0)
        with np.errstate(invalid="ignore", divide="ignore"):
            sd = np.nanstd(np.where(np.isfinite(x), x, np.nan), axis=0) if count.any() \
                else np.zeros(x.shape[1:])
        sd = np.where(count >= 2, np.nan_to_num(sd), 0.0)
        out = sd.copy()  # widened: the largest SD within ``widen`` steps
        for shift in range(1, widen + 1):
            out[shift:] = np.maximum(out[shift:], sd[:-shift])
            out[:-shift] = np.maximum(out[:-shift], sd[shift:])
        return kappa * out

    last = min(steps, runs.com_speed.shape[1])  # after the rise's last step
    finish = [np.nanstd(runs.com[:, last, 1]), np.nanstd(runs.com_speed[:, last - 1])]
    weight = body.mass * 9.81
    support_cap = MAX_SUPPORT_BACKOFF * weight * np.array([-body.heel_x, body.toe_x, 1.0])
    backoff = BackOff(np.minimum(spread(_padded(runs.support_slack, steps)), support_cap),
                      np.minimum(spread(feedback), MAX_TORQUE_BACKOFF),
                      np.minimum(spread(state[..., :3]), MAX_JOINT_BACKOFF),
                      np.minimum(kappa * np.nan_to_num(np.array(finish)), MAX_FINISH_BACKOFF))
    return replace(backoff, **{name: np.zeros_like(getattr(backoff, name))
                               for name in LIMITS if name not in limits})


def _padded(x: np.ndarray, steps: int) -> np.ndarray:
    """The first ``steps`` control steps of rollout arrays (E, T, ...), NaN where none ran."""
    if x.shape[1] >= steps:
        return x[:, :steps]
    pad = np.full((x.shape[0], steps - x.shape[1], *x.shape[2:]), np.nan)
    return np.concatenate([x, pad], axis=1)


def solve_stochastic(omega: float, *, body: BodyModel = REFERENCE_BODY,
                     task: TaskConfig = TaskConfig(), config: OptimalConfig = OptimalConfig(),
                     stochastic: StochasticConfig = StochasticConfig(),
                     start: np.ndarray | None = None,
                     warm_start: OptimalSolution | None = None,
                     backoff: BackOff | None = None,
                     solver: OptimalSolver | None = None) -> StochasticSolution:
    """The reference at ``omega`` on the noisy body: the optimum with ``backoff`` (none: the
    deterministic optimum; a neighbour's: :func:`solve_grid`), from ``warm_start`` if given,
    then ``stochastic.iterations`` re-solves, each with the limits backed off by the last
    closed loop's measured spread (halfway there where that re-solve fails to converge); the
    iterate with the best Monte-Carlo mean return is kept. With ``kappa_choices`` the
    iteration runs once per kappa from the same first rise, and the best iterate of all is
    kept (each iterate's record names its kappa)."""
    began = time.process_time()
    task = replace(task, omega=float(omega))
    solver = solver or OptimalSolver(body, task, config)
    s = stochastic
    fail_fast = s.resolve == "fail-fast"
    first = solver.solve(omega, start, warm_start, backoff,
                         fail_fast=fail_fast and backoff is not None)
    if not first.converged and backoff is not None:
        first = solver.solve(omega, start, warm_start)  # the neighbour's back-off was too much
        backoff = None
    first_backoff = backoff or BackOff.zero(first.steps)
    history: list[dict] = []
    best: tuple[float, OptimalSolution, TrackingController, BackOff, float] | None = None
    kappas = (s.kappa, *s.kappa_choices)
    first_loop: tuple[TrackingController, Rollouts] | None = None  # shared by every kappa
    for kappa in kappas:
        nominal, backoff, runs_of_kappa = first, first_backoff, []
        for iterate in range(s.iterations + 1):
            if iterate == 0 and first_loop is not None:
                controller, runs = first_loop
            else:
                controller = tracking_controller(nominal, body, task, config)
                runs = closed_loop_rollouts(controller, omega, s.start_noise, s.episodes,
                                            s.seed, body=body, task=task, config=config,
                                            motor_noise=s.motor_noise)
                first_loop = first_loop or (controller, runs)
            mean = float(runs.returns.mean())
            runs_of_kappa.append({"iterate": iterate, "steps": nominal.steps,
                                  "nominal_return": nominal.predicted_return,
                                  "success_rate": float(runs.success.mean()),
                                  "mean_return": mean,
                                  **({"kappa": kappa} if len(kappas) > 1 else {})})
            if best is None or mean > best[0]:
                best = (mean, nominal, controller, backoff, kappa)
            if iterate == s.iterations or (iterate > 0 and _settled(runs_of_kappa)):
                break
            wanted = spread_backoff(runs, controller, kappa, s.widen, body, s.limits)
            for share in (1.0, 0.5, 0.25):  # towards the spread's back-off, as far as it solves
                trial = _between(backoff.at(wanted.steps), wanted, share)
                candidate = (solver.solve(omega, start, warm_start=nominal, backoff=trial,
                                          fail_fast=fail_fast)
                             if s.resolve != "fixed" else
                             solver.solve_at(nominal.steps, omega, nominal, start, trial.at(
                                 nominal.steps)))
                if candidate.converged:
                    nominal, backoff = candidate, trial
                    break
            else:
                break  # no tighter rise solves: keep the best so far
        history += runs_of_kappa
    _, nominal, controller, backoff, kappa = best
    return StochasticSolution(nominal, controller, backoff, history,
                              time.process_time() - began, kappa)


def _settled(history: list[dict]) -> bool:
    """Whether the last two iterates stood up in the same share of the (same seeded) rollouts
    with the same mean return (to 0.1): the closed loop, and so the spread the next back-off
    is made from, has not changed: the back-off has reached its fixed point (docs O8)."""
    last, before = history[-1], history[-2]
    return (last["success_rate"] == before["success_rate"]
            and abs(last["mean_return"] - before["mean_return"]) < 0.1)


def _between(a: BackOff, b: BackOff, share: float) -> BackOff:
    """The back-off ``share`` of the way from ``a`` to ``b``."""
    def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (1 - share) * x + share * y

    return BackOff(mix(a.support, b.support), mix(a.torque, b.torque), mix(a.joints, b.joints),
                   mix(a.finish, b.finish))


def solve_grid(omegas, *, body: BodyModel = REFERENCE_BODY, task: TaskConfig = TaskConfig(),
               config: OptimalConfig = OptimalConfig(),
               stochastic: StochasticConfig = StochasticConfig(),
               start: np.ndarray | None = None, log=None) -> list[StochasticSolution]:
    """:func:`solve_stochastic` at each of ``omegas`` (in their order): the middle omega
    first, then outwards both ways, each from its neighbour's rise and back-off."""
    order = sorted(float(w) for w in omegas)
    if not order:
        raise ValueError("stochastic: give at least one omega")
    mid = len(order) // 2
    solver = OptimalSolver(body, task, config)
    done: dict[float, StochasticSolution] = {}

    def one(w: float, near: StochasticSolution | None) -> None:
        done[w] = solve_stochastic(
            w, body=body, task=task, config=config, stochastic=stochastic, start=start,
            warm_start=None if near is None else near.nominal,
            backoff=None if near is None else near.backoff, solver=solver)
        if log:
            h = done[w].history
            log(f"omega {w:.2f}: {done[w].nominal.steps} steps, Monte-Carlo success "
                f"{max(r['success_rate'] for r in h):.2f}, {done[w].solve_seconds:.1f} s CPU")

    one(order[mid], None)
    for i in range(mid + 1, len(order)):
        one(order[i], done[order[i - 1]])
    for i in range(mid - 1, -1, -1):
        one(order[i], done[order[i + 1]])
    return [done[float(w)] for w in omegas]


#: the normal's 97.5 % quantile (95 % intervals)
Z95 = 1.959964


def wilson_interval(successes: int, n: int) -> list[float]:
    """The 95 % Wilson score interval of a success rate."""
    p, z = successes / n, Z95
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]


def judge(runs: Rollouts) -> dict:
    """Success rate and mean return of Monte-Carlo rollouts, with their 95 % intervals."""
    n = len(runs.returns)
    mean, sd = float(runs.returns.mean()), float(runs.returns.std(ddof=1))
    return {"episodes": n, "success_rate": float(runs.success.mean()),
            "success_interval": wilson_interval(int(runs.success.sum()), n),
            "mean_return": mean,
            "mean_return_interval": [mean - Z95 * sd / math.sqrt(n),
                                     mean + Z95 * sd / math.sqrt(n)],
            "reasons": {TERMINATION_REASONS[c] or "running": int((runs.code == c).sum())
                        for c in np.unique(runs.code)}}


def evaluate(controller: TrackingController, omega: float, *, episodes: int = 256,
             seed: int = 1_000_000, body: BodyModel = REFERENCE_BODY,
             task: TaskConfig = TaskConfig(), config: OptimalConfig = OptimalConfig(),
             motor_noise: MotorNoise = DEFAULT_NOISE, start_noise: float = 0.01) -> dict:
    """:func:`judge` of ``controller``'s Monte Carlo on the noisy body, on seeds ``seed + i``
    (other than the solver's)."""
    return judge(closed_loop_rollouts(controller, omega, start_noise, episodes, seed, body=body,
                                      task=replace(task, omega=float(omega)), config=config,
                                      motor_noise=motor_noise))
