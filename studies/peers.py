"""The normalisers ``studies.benchmark`` compares, by name, on one simulated contact.

Every peer gets the same :class:`PeerContext` (one simulator, its noise model and search space)
and the budgets to answer at, and returns one :class:`Answer` per budget: the pose it would return
had it been stopped after that many readings, with the time it spent. Sequential methods answer
every budget from one run (their state after ``n`` readings is what a run of budget ``n`` ends
with); methods whose design depends on the budget (``grid``, ``force-model``) run once per budget
on a fresh noise stream.

* ``best`` — ours (:func:`studies.methods.get_method` ``"best"``): centre-of-pressure wrench
  objective, LogEI maximised on a dense grid, the centre of the readings' friction circle returned.
* ``paper`` — the RUSOpt replica: eq. 6, EI with xi = 0.45, the GP's top pose returned.
* ``skopt`` — scikit-optimize's ``gp_minimize`` as the paper's wording suggests it was used: eq. 6
  (lambda = 0.3, epsilon = 1), ``acq_func="EI"``, ``xi = 0.45``, the best observed pose returned.
* ``optuna-gp``, ``optuna-tpe`` — Optuna's ``GPSampler`` and ``TPESampler`` on our
  centre-of-pressure objective (so they differ from ``best`` only in the optimiser), the best
  trial returned.
* ``random`` — uniform poses, the best observed on the centre-of-pressure objective.
* ``grid`` — an even grid over the limits (``floor(sqrt(n))^2`` points in 2-D), the best observed.
* ``force-model`` — Jiang et al. (TIE 2021): sweep each rotation, fit the lateral force to a
  sinusoid, take the zero crossing (:func:`studies.force_model.sinusoid_zero_crossing_deg`); in
  2-D half the budget sweeps in-plane, the rest out-plane at the in-plane estimate.
* ``force-direction`` — one reading at the centre of the limits, the pose along the measured force
  (:func:`studies.force_model.normal_from_force_deg`): one evaluation whatever the budget.

The model-based peers start from the same number of random poses as ``best`` (``n_init``), so
that no peer loses the small budgets to a longer default warm-up. A failed reading gives the
black-box peers the worst value seen so far (they cannot skip a trial); the BO loop records it and
does not train on it. skopt and Optuna are optional extras (``pip install rusopt_mobo[peers]``);
without them their peers raise :class:`studies.errors.PeerUnavailableError`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import torch

from rusopt_mobo import BOState, EvaluationFailed, SearchSpace, run_bo
from sim.probes import ProbeGeometry
from studies.errors import PeerUnavailableError, StudyConfigError
from studies.force_model import normal_from_force_deg, sinusoid_zero_crossing_deg
from studies.force_objective import SimulatedForceObjective
from studies.methods import ABLATIONS, Method, get_method


@dataclass(frozen=True)
class Answer:
    """A peer's returned pose after a number of readings.

    Attributes:
        budget: the budget asked for.
        evaluations: readings actually taken (``force-direction`` takes 1, 2-D ``grid`` a square).
        x_deg: ``(d,)`` the returned angles, degrees, in ``space.names`` order.
        compute_s: the peer's own time (model fits, acquisition, bookkeeping), seconds.
        evaluation_s: time spent in force readings, seconds.
    """

    budget: int
    evaluations: int
    x_deg: tuple[float, ...]
    compute_s: float
    evaluation_s: float


@dataclass
class PeerContext:
    """What every peer is given: a fresh objective on demand, the space, the probe, the seed.

    Attributes:
        new_objective: ``method -> objective`` over the simulator with the noise stream reset to
            the run's seed (the ``method`` sets the scalar objective the readings map to).
        space: the search space.
        probe: the probe geometry.
        nominal: ``3 x 3`` the scene's nominal probe frame.
        seed: the run's seed.
        n_init: random initial poses of the model-based peers.
    """

    new_objective: Callable[[Method], SimulatedForceObjective]
    space: SearchSpace
    probe: ProbeGeometry
    nominal: np.ndarray
    seed: int
    n_init: int


class _Clock:
    """Counts readings and splits wall time into readings and everything else."""

    def __init__(self, objective: SimulatedForceObjective) -> None:
        self.objective = objective
        self.t0 = time.perf_counter()
        self.eval_s: list[float] = []
        self.values: list[float] = []

    def __call__(self, x_deg: torch.Tensor) -> tuple[float, dict[str, Any]]:
        start = time.perf_counter()
        try:
            return self.objective(x_deg)
        finally:
            self.eval_s.append(time.perf_counter() - start)

    def value(self, x_deg: Sequence[float]) -> float:
        """The scalar objective at ``x_deg`` (a failure counts as the worst value seen so far)."""
        try:
            v, _ = self(torch.as_tensor(np.asarray(x_deg, dtype=float), dtype=torch.double))
        except EvaluationFailed:
            v = min(self.values, default=0.0)
        self.values.append(v)
        return v

    def answer(self, budget: int, x_deg: Sequence[float], n: int | None = None, at: float | None = None) -> Answer:
        n = len(self.eval_s) if n is None else n
        wall = (time.perf_counter() if at is None else at) - self.t0
        ev = float(sum(self.eval_s[:n]))
        return Answer(budget, n, tuple(float(v) for v in x_deg), max(wall - ev, 0.0), ev)


def _method(ctx: PeerContext, name: str) -> Method:
    """The method ``name`` for this run's search and probe (its objective maps the readings)."""
    return get_method(name, dim=ctx.space.dim, probe=ctx.probe, rotation=ctx.space.rotation)


def _best_observed(xs: list[Sequence[float]], values: list[float], n: int) -> Sequence[float]:
    i = int(np.argmax(values[:n]))  # first of equal values
    return xs[i]


class _Recorder:
    """A never-stopping rule that notes ``(readings, recommended pose, time)`` after every fit."""

    def __init__(self) -> None:
        self.trace: dict[int, tuple[torch.Tensor, float]] = {}

    def __call__(self, state: BOState) -> None:
        if state.model is not None and state.recommendations:
            self.trace[len(state.history)] = (state.recommendations[-1], time.perf_counter())
        return None


def _bo_peer(name: str) -> Callable[[PeerContext, Sequence[int]], list[Answer]]:
    def run(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
        method = _method(ctx, name)
        method = Method(**{**method.__dict__, "n_init": ctx.n_init})
        clock = _Clock(ctx.new_objective(method))
        recorder = _Recorder()
        result = run_bo(
            clock,
            ctx.space,
            budget=max(budgets),
            **method.bo_options(),
            stopping=recorder,
            seed=ctx.seed,
        )
        end = time.perf_counter()
        if result.recommended_x_deg is not None:
            recorder.trace[len(result.history)] = (result.recommended_x_deg, end)
        out = []
        for b in budgets:
            n = min(b, len(result.history))
            if n in recorder.trace:
                x, at = recorder.trace[n]
            else:  # fewer than 2 successful readings by then: the best (or first) observed pose
                ok = [e for e in result.history[:n] if e.failed is None]
                x, at = (max(ok, key=lambda e: e.value).x_deg if ok else result.history[0].x_deg), end
            out.append(clock.answer(b, x.tolist(), n=n, at=at))
        return out

    return run


def _black_box_answers(clock: _Clock, xs: list[Sequence[float]], marks: dict[int, float], budgets: Sequence[int]) -> list[Answer]:
    return [clock.answer(b, _best_observed(xs, clock.values, b), n=b, at=marks[b]) for b in budgets]


def _random(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
    clock = _Clock(ctx.new_objective(_method(ctx, "best")))
    xs = ctx.space.sample_uniform(max(budgets), ctx.seed).tolist()
    marks = {}
    for i, x in enumerate(xs, start=1):
        clock.value(x)
        marks[i] = time.perf_counter()
    return _black_box_answers(clock, xs, marks, budgets)


def _grid(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
    out = []
    lo, hi = ctx.space.limits_deg
    for b in budgets:
        clock = _Clock(ctx.new_objective(_method(ctx, "best")))
        k = b if ctx.space.dim == 1 else max(int(math.isqrt(b)), 1)
        axis = np.linspace(lo, hi, k) if k > 1 else np.array([(lo + hi) / 2])
        xs = [list(p) for p in (axis[:, None] if ctx.space.dim == 1 else np.array(np.meshgrid(axis, axis, indexing="ij")).reshape(2, -1).T)]
        for x in xs:
            clock.value(x)
        out.append(clock.answer(b, _best_observed(xs, clock.values, len(xs))))
    return out


def _skopt(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
    try:
        from skopt import gp_minimize
    except ImportError as exc:
        raise PeerUnavailableError(f"peer 'skopt' needs scikit-optimize (pip install 'rusopt_mobo[peers]'): {exc}") from None
    clock = _Clock(ctx.new_objective(_method(ctx, "paper")))
    xs: list[list[float]] = []
    marks: dict[int, float] = {}

    def f(x: list[float]) -> float:
        xs.append([float(v) for v in x])
        return -clock.value(x)

    def mark(_res: Any) -> None:
        marks[len(xs)] = time.perf_counter()

    lo, hi = ctx.space.limits_deg
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "The objective has been evaluated at this point before"
        gp_minimize(
            f,
            [(float(lo), float(hi))] * ctx.space.dim,
            n_calls=max(budgets),
            n_initial_points=ctx.n_init,
            acq_func="EI",
            xi=0.45,
            random_state=ctx.seed,
            callback=mark,
        )
    return _black_box_answers(clock, xs, marks, budgets)


def _optuna(kind: str) -> Callable[[PeerContext, Sequence[int]], list[Answer]]:
    def run(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
        try:
            import optuna
        except ImportError as exc:
            raise PeerUnavailableError(f"peer 'optuna-{kind}' needs optuna (pip install 'rusopt_mobo[peers]'): {exc}") from None
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        if kind == "gp":
            sampler = optuna.samplers.GPSampler(seed=ctx.seed, n_startup_trials=ctx.n_init)
        else:
            sampler = optuna.samplers.TPESampler(seed=ctx.seed, n_startup_trials=ctx.n_init)
        clock = _Clock(ctx.new_objective(_method(ctx, "best")))
        lo, hi = ctx.space.limits_deg
        xs: list[list[float]] = []
        marks: dict[int, float] = {}

        def f(trial: Any) -> float:
            x = [trial.suggest_float(name, float(lo), float(hi)) for name in ctx.space.names]
            xs.append(x)
            v = clock.value(x)
            return v

        def mark(_study: Any, _trial: Any) -> None:
            marks[len(xs)] = time.perf_counter()

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GPSampler is flagged experimental in some releases
            study = optuna.create_study(direction="maximize", sampler=sampler)
            study.optimize(f, n_trials=max(budgets), callbacks=[mark])
        return _black_box_answers(clock, xs, marks, budgets)

    return run


def _lateral(force_n: Sequence[float], rotation: str) -> float:
    return float(force_n[0] if rotation == "in-plane" else force_n[1])


def _sweep(clock: _Clock, ctx: PeerContext, rotation: str, n: int, fixed: dict[str, float]) -> float | None:
    """Sweep ``rotation`` over the limits in ``n`` readings; the sinusoid's zero crossing."""
    lo, hi = ctx.space.limits_deg
    angles, lateral = [], []
    for a in np.linspace(lo, hi, n) if n > 1 else [0.5 * (lo + hi)]:
        pose = {**fixed, ("in_plane" if rotation == "in-plane" else "out_plane"): float(a)}
        x = [pose[k] for k in ctx.space.names]
        try:
            _, info = clock(torch.tensor(x, dtype=torch.double))
        except EvaluationFailed:
            continue
        angles.append(float(a))
        lateral.append(_lateral(info["force_n"], rotation))
    if len(angles) < 2:
        return None
    return float(np.clip(sinusoid_zero_crossing_deg(np.array(angles), np.array(lateral)), lo, hi))


def _force_model(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
    out = []
    for b in budgets:
        clock = _Clock(ctx.new_objective(_method(ctx, "best")))
        if ctx.space.dim == 1:
            theta = _sweep(clock, ctx, ctx.space.rotation, b, {"in_plane": 0.0, "out_plane": 0.0})
            x = [0.0 if theta is None else theta]
        else:
            ip = _sweep(clock, ctx, "in-plane", b // 2, {"in_plane": 0.0, "out_plane": 0.0})
            ip = 0.0 if ip is None else ip
            op = _sweep(clock, ctx, "out-plane", b - b // 2, {"in_plane": ip, "out_plane": 0.0})
            x = [ip, 0.0 if op is None else op]
        out.append(clock.answer(b, x))
    return out


def _force_direction(ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
    clock = _Clock(ctx.new_objective(_method(ctx, "best")))
    lo, hi = ctx.space.limits_deg
    centre = 0.5 * (lo + hi)
    x = [centre] * ctx.space.dim
    try:
        _, info = clock(torch.tensor(x, dtype=torch.double))
        pose = dict(zip(("in_plane", "out_plane"), (0.0, 0.0)))
        pose.update(dict(zip(ctx.space.names, x)))
        ip, op = normal_from_force_deg(np.array(info["force_n"]), pose["in_plane"], pose["out_plane"], ctx.nominal)
        est = {"in_plane": ip, "out_plane": op}
        x = [float(np.clip(est[k], lo, hi)) for k in ctx.space.names]
    except (EvaluationFailed, StudyConfigError):
        pass  # no usable reading: the centre stands
    a = clock.answer(1, x)
    return [Answer(b, a.evaluations, a.x_deg, a.compute_s, a.evaluation_s) for b in budgets]


PeerFn = Callable[[PeerContext, Sequence[int]], list[Answer]]

PEERS: dict[str, PeerFn] = {
    "best": _bo_peer("best"),
    "paper": _bo_peer("paper"),
    "skopt": _skopt,
    "optuna-gp": _optuna("gp"),
    "optuna-tpe": _optuna("tpe"),
    "random": _random,
    "grid": _grid,
    "force-model": _force_model,
    "force-direction": _force_direction,
}
r"""Every benchmarked method by name; ``best`` first."""

PEER_SEED_LIMITS: dict[str, int] = {"skopt": 2**32, "optuna-gp": 2**32, "optuna-tpe": 2**32}
r"""Peers whose library takes a seed only below a bound (numpy's ``RandomState``: 2**32), which
the benchmark checks before any run; a larger one failed every such run, and the study ended 0."""

ABLATION_PEERS: dict[str, PeerFn] = {name: _bo_peer(name) for name in ABLATIONS}
r"""``best`` with one idea taken out (:data:`studies.methods.ABLATIONS`): the benchmark's ablation,
run like ``best`` but not counted as peers."""


def run_peer(name: str, ctx: PeerContext, budgets: Sequence[int]) -> list[Answer]:
    """Run peer ``name`` on ``ctx`` and return its :class:`Answer` at each budget (ascending).

    Raises:
        StudyConfigError: on an unknown peer or budgets that are not positive integers.
        PeerUnavailableError: if the peer's library is not installed.
    """
    runner = PEERS.get(name) or ABLATION_PEERS.get(name)
    if runner is None:
        raise StudyConfigError(f"unknown peer {name!r}; allowed: {', '.join([*PEERS, *ABLATION_PEERS])}")
    bs = sorted({int(b) for b in budgets})
    if not bs or bs[0] < 1:
        raise StudyConfigError(f"budgets must be integers >= 1; got {list(budgets)}")
    return runner(ctx, bs)
