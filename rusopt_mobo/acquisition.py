r"""Acquisition functions by name: a registry of factories, the built-ins, and a maximiser.

The registry works like BoTorch's input-constructor registry: a name maps to a factory, a second
registration of a name is refused unless ``overwrite=True``, and the built-ins register through
the same :func:`register_acquisition` as any plug-in.

Factory contract::

    factory(model, train_X, train_Y, bounds, **options) -> AcquisitionFunction

with ``train_X`` ``n x d`` angles in degrees, ``train_Y`` ``n x 1`` objective values and
``bounds`` ``2 x d`` degrees. The acquisition is evaluated on ``b x 1 x d`` points in degrees
and returns ``b`` real floating-point values, larger is better (``+inf`` is refused; NaN and
``-inf`` read as the worst); a one-shot acquisition (BoTorch's knowledge
gradients) on ``b x q_aug x d``, the candidate with its fantasy points (:mod:`rusopt_mobo.one_shot`). :func:`build_acquisition` checks that contract, and
the loops check every call while they maximise a plug-in (:func:`checked_acquisition`). Before
their first evaluation the loops build the acquisition once on three placeholder points
(:mod:`rusopt_mobo.preflight`), so a factory is called once more than there are iterations.

Multi-objective factories (registered with ``multi_objective=True``, used by
:func:`rusopt_mobo.run_mobo`) follow the same contract with ``train_Y`` ``n x k`` (every modelled
outcome: the objectives and any constrained outcomes) and three keyword options the loop always
passes, named as BoTorch names them::

    factory(model, train_X, train_Y, bounds, *, ref_point, objective, constraints, **options)

``ref_point`` is the ``m`` reference point in objective space (maximisation), ``objective`` an
``MCMultiOutputObjective`` selecting the ``m`` objectives from the ``k`` outcomes (or ``None``
when every outcome is an objective) and ``constraints`` a list of BoTorch outcome constraints
(callables ``samples -> slack``, feasible where ``< 0``) or ``None``.
"""

from __future__ import annotations

import inspect
import math
import numbers
import re
import warnings
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Mapping, Protocol, overload

import torch
from botorch.acquisition import (
    AcquisitionFunction,
    ExpectedImprovement,
    LogExpectedImprovement,
    UpperConfidenceBound,
)
from botorch.acquisition.acquisition import OneShotAcquisitionFunction
from botorch.acquisition.multi_objective.logei import (
    qLogNoisyExpectedHypervolumeImprovement,
)
from botorch.acquisition.multi_objective.parego import qLogNParEGO
from botorch.acquisition.multi_objective.objective import MCMultiOutputObjective
from botorch.exceptions.errors import UnsupportedError
from botorch.exceptions.warnings import NumericsWarning, OptimizationWarning
from botorch.models.model import Model
from botorch.optim import optimize_acqf
from botorch.sampling import SobolQMCNormalSampler
from gpytorch.utils.warnings import NumericalWarning
from torch import Tensor

from rusopt_mobo.checks import as_real, check_int
from rusopt_mobo.errors import AcquisitionError, InvalidArgumentError, PluginError, RusoptError, one_line
from rusopt_mobo.one_shot import augmented_batch, is_one_shot, maximize_one_shot

PAPER_XI: float = 0.45
r"""The paper's EI exploration margin xi (Sec. IV: eps = 1.0, xi = 0.45, lam = 0.3)."""


class AcquisitionFactory(Protocol):
    r"""Builds an acquisition function from a fitted model and its training data."""

    def __call__(
        self, model: Model, train_X: Tensor, train_Y: Tensor, bounds: Tensor, **options: Any
    ) -> AcquisitionFunction:
        r"""Build the acquisition.

        Args:
            model: a fitted single-outcome model on angles in degrees.
            train_X: ``n x d`` training angles, degrees.
            train_Y: ``n x 1`` training objective values.
            bounds: ``2 x d`` search bounds, degrees.
            **options: factory-specific options (e.g. ``xi``, ``beta``).

        Returns:
            An ``AcquisitionFunction`` mapping ``b x 1 x d`` points to ``b`` values.
        """
        ...


_REGISTRY: dict[str, AcquisitionFactory] = {}
_MULTI_OBJECTIVE: set[str] = set()


@overload
def register_acquisition(
    name: str, factory: None = None, *, multi_objective: bool = False, overwrite: bool = False
) -> Callable[[AcquisitionFactory], AcquisitionFactory]: ...


@overload
def register_acquisition(
    name: str,
    factory: AcquisitionFactory,
    *,
    multi_objective: bool = False,
    overwrite: bool = False,
) -> AcquisitionFactory: ...


def register_acquisition(
    name: str,
    factory: AcquisitionFactory | None = None,
    *,
    multi_objective: bool = False,
    overwrite: bool = False,
) -> AcquisitionFactory | Callable[[AcquisitionFactory], AcquisitionFactory]:
    r"""Register an acquisition factory under a name; also usable as a decorator.

    Example:
        >>> @register_acquisition("pm")
        ... def posterior_mean(model, train_X, train_Y, bounds):
        ...     return PosteriorMean(model)

    Args:
        name: a non-empty name without whitespace or commas, not starting with ``-`` (a
            ``--acquisition`` value), unique in the registry.
        factory: the factory; omit it to get a decorator.
        multi_objective: the factory takes ``n x k`` outcomes and the ``ref_point``,
            ``objective`` and ``constraints`` options (see the module docstring); only
            :func:`rusopt_mobo.run_mobo` uses it, and :func:`rusopt_mobo.run_bo` refuses it.
        overwrite: replace an existing registration instead of refusing it.

    Returns:
        The factory (or, without one, a decorator that registers and returns it).

    Raises:
        AcquisitionError: if the name is empty, not one word (above) or taken (and not
            ``overwrite``), or the factory is not callable.
    """
    # One word, as a --acquisition value and an item of the "allowed: a, b" lists of errors.
    if not isinstance(name, str) or not re.fullmatch(r"[^\s,]+", name) or name.startswith("-"):
        raise AcquisitionError(
            f"acquisition name must be a non-empty string without whitespace or commas, not starting with '-'; got {name!r}"
        )
    if factory is None:
        return lambda f: register_acquisition(
            name, f, multi_objective=multi_objective, overwrite=overwrite
        )
    if not callable(factory):
        raise AcquisitionError(
            f"acquisition factory for {name!r} must be callable; got {type(factory).__name__}"
        )
    if name in _REGISTRY and not overwrite:
        raise AcquisitionError(
            f"acquisition {name!r} is already registered; pass overwrite=True to replace it"
        )
    _REGISTRY[name] = factory
    _MULTI_OBJECTIVE.discard(name)
    if multi_objective:
        _MULTI_OBJECTIVE.add(name)
    return factory


@contextmanager
def registrations_undone_on_error() -> Iterator[None]:
    """Undo the registrations made in the ``with`` body if it raises (a plug-in whose import
    failed half-way), so that loading it again, fixed, does not read "already registered"."""
    registry, multi = dict(_REGISTRY), set(_MULTI_OBJECTIVE)
    try:
        yield
    except BaseException:
        _REGISTRY.clear()
        _REGISTRY.update(registry)
        _MULTI_OBJECTIVE.clear()
        _MULTI_OBJECTIVE.update(multi)
        raise


def unregister_acquisition(name: str) -> None:
    r"""Remove a plug-in's registration (typically in a test's teardown).

    A plug-in registered over a built-in name (``overwrite=True``) gives the name back to the
    package's own factory: deleting it would have removed ``"logei"`` for the rest of the process.
    A built-in name no plug-in replaced is left as it is.

    Raises:
        AcquisitionError: if the name is not registered.
    """
    get_acquisition_factory(name)
    builtin = _BUILTIN_NAMES.get(name)
    if builtin is not None:
        factory, multi_objective = builtin
        register_acquisition(name, factory, multi_objective=multi_objective, overwrite=True)
        return
    del _REGISTRY[name]
    _MULTI_OBJECTIVE.discard(name)


def get_acquisition_factory(name: str) -> AcquisitionFactory:
    r"""The factory registered under a name.

    Raises:
        AcquisitionError: on an unknown name; the message lists the registered names.
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise AcquisitionError(
            f"unknown acquisition {name!r}; allowed: {', '.join(available_acquisitions())}"
        ) from None


def available_acquisitions(multi_objective: bool | None = None) -> list[str]:
    r"""The registered acquisition names, sorted.

    Args:
        multi_objective: ``True`` for the multi-objective ones only, ``False`` for the
            single-objective ones only, ``None`` (default) for all.
    """
    if multi_objective is None:
        return sorted(_REGISTRY)
    return sorted(n for n in _REGISTRY if (n in _MULTI_OBJECTIVE) == multi_objective)


def is_multi_objective(name: str) -> bool:
    r"""Whether the acquisition registered under ``name`` is multi-objective.

    Raises:
        AcquisitionError: on an unknown name.
    """
    get_acquisition_factory(name)
    return name in _MULTI_OBJECTIVE


def _finite_option(name: str, key: str, value: Any, *, minimum: float | None = None) -> float:
    number = as_real(value)  # not "2" or True, which float() would take
    if number is None or not math.isfinite(number) or (minimum is not None and number < minimum):
        bound = f" >= {minimum}" if minimum is not None else ""
        raise AcquisitionError(
            f"option {key} of acquisition {name!r} must be a finite number{bound}; got {value!r}"
        )
    return number


def _legacy_ei(model: Model, best_f: Tensor) -> ExpectedImprovement:
    # BoTorch warns that analytic EI underflows where LogEI does not. The replica uses EI on
    # purpose (the paper's eq. 7); "logei" is the recommended alternative.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericsWarning)
        return ExpectedImprovement(model, best_f=best_f)


def paper_ei(
    model: Model, train_X: Tensor, train_Y: Tensor, bounds: Tensor, *, xi: float = PAPER_XI
) -> ExpectedImprovement:
    r"""The paper's EI with exploration margin xi (RUSOpt eq. 7, ``eq:ei``), as ``"paper_ei"``.

    ``EI(p) = (mu(p) - F^+ - xi) Phi(Z) + sigma(p) phi(Z)``. BoTorch's ``ExpectedImprovement``
    has no xi, so it is folded into the incumbent: ``best_f = max(train_Y) + xi``, in objective
    units (the model's posterior is on the original scale). This is the only hand-configured
    acquisition in the package; every other one is a BoTorch acquisition used as is.

    Args:
        model: a fitted single-outcome model.
        train_X: ``n x d`` training angles, degrees (unused).
        train_Y: ``n x 1`` training objective values.
        bounds: ``2 x d`` bounds, degrees (unused).
        xi: the exploration margin, objective units (paper: 0.45).
    """
    xi = _finite_option("paper_ei", "xi", xi)
    return _legacy_ei(model, best_f=train_Y.max() + xi)


def ei(model: Model, train_X: Tensor, train_Y: Tensor, bounds: Tensor) -> ExpectedImprovement:
    r"""Analytic EI with ``best_f = max(train_Y)`` (xi = 0), registered as ``"ei"``."""
    return _legacy_ei(model, best_f=train_Y.max())


def logei(
    model: Model, train_X: Tensor, train_Y: Tensor, bounds: Tensor
) -> LogExpectedImprovement:
    r"""BoTorch's ``LogExpectedImprovement`` with ``best_f = max(train_Y)``, as ``"logei"``.

    Numerically robust where EI underflows to exactly zero (Ament et al. 2023).
    """
    return LogExpectedImprovement(model, best_f=train_Y.max())


def ucb(
    model: Model, train_X: Tensor, train_Y: Tensor, bounds: Tensor, *, beta: float = 2.0
) -> UpperConfidenceBound:
    r"""BoTorch's ``UpperConfidenceBound``, ``mu + sqrt(beta) * sigma``, registered as ``"ucb"``.

    Args:
        beta: the exploration weight, ``>= 0`` (default 2.0).
    """
    beta = _finite_option("ucb", "beta", beta, minimum=0.0)
    return UpperConfidenceBound(model, beta=beta)


def _mc_samples(name: str, mc_samples: Any) -> int:
    # numpy's integers too, as budgets, q and seeds take them.
    if isinstance(mc_samples, bool) or not isinstance(mc_samples, numbers.Integral) or mc_samples < 1:
        raise AcquisitionError(
            f"option mc_samples of acquisition {name!r} must be an integer >= 1; "
            f"got {mc_samples!r}"
        )
    return int(mc_samples)


def qlognehvi(
    model: Model,
    train_X: Tensor,
    train_Y: Tensor,
    bounds: Tensor,
    *,
    ref_point: Tensor,
    objective: MCMultiOutputObjective | None = None,
    constraints: list[Callable[[Tensor], Tensor]] | None = None,
    mc_samples: int = 128,
) -> qLogNoisyExpectedHypervolumeImprovement:
    r"""BoTorch's ``qLogNoisyExpectedHypervolumeImprovement``, registered as ``"qlognehvi"``.

    Noisy EHVI in log space (Daulton et al. 2021; Ament et al. 2023) over the observed points
    ``train_X`` as the baseline (pruned to those likely on the Pareto front), with a Sobol QMC
    sampler of ``mc_samples`` base samples, as in BoTorch's multi-objective tutorial.

    Args:
        model: a fitted ``k``-output model on angles in degrees.
        train_X: ``n x d`` observed angles, degrees (the baseline).
        train_Y: ``n x k`` observed outcomes (unused: the model's posterior is the baseline).
        bounds: ``2 x d`` bounds, degrees (unused).
        ref_point: ``m`` reference point in objective space (the objective's outputs),
            maximisation.
        objective: maps the ``k`` outcomes to the ``m`` objectives (``None``: all, as they are).
            :func:`rusopt_mobo.run_mobo` passes a ``WeightedMCMultiOutputObjective`` that
            divides each objective by its spread, and the reference point in those units.
        constraints: BoTorch outcome constraints, feasible where ``< 0``.
        mc_samples: QMC base samples (default 128).
    """
    sampler = SobolQMCNormalSampler(torch.Size([_mc_samples("qlognehvi", mc_samples)]))
    return qLogNoisyExpectedHypervolumeImprovement(
        model=model,
        ref_point=torch.as_tensor(ref_point, dtype=train_X.dtype).tolist(),
        X_baseline=train_X,
        sampler=sampler,
        objective=objective,
        constraints=constraints,
        prune_baseline=True,
    )


def qlognparego(
    model: Model,
    train_X: Tensor,
    train_Y: Tensor,
    bounds: Tensor,
    *,
    ref_point: Tensor,
    objective: MCMultiOutputObjective | None = None,
    constraints: list[Callable[[Tensor], Tensor]] | None = None,
    weights: list[float] | Tensor | None = None,
    mc_samples: int = 128,
) -> qLogNParEGO:
    r"""BoTorch's ``qLogNParEGO``, registered as ``"qlognparego"``.

    Noisy log-EI of an augmented Chebyshev scalarisation of the objectives (Knowles 2005;
    Daulton et al. 2020), normalised by the posterior mean at ``train_X``. Without ``weights``
    the scalarisation weights are drawn from the unit simplex at every call (ParEGO proper,
    seeded by the loop); with them the scalarisation is fixed, which is the scalarised
    single-objective baseline of ``studies.pareto``.

    Args:
        model: a fitted ``k``-output model on angles in degrees.
        train_X: ``n x d`` observed angles, degrees (the baseline).
        train_Y: ``n x k`` observed outcomes (unused).
        bounds: ``2 x d`` bounds, degrees (unused).
        ref_point: ``m`` reference point (unused: ParEGO has none; taken for the contract).
        objective: maps the ``k`` outcomes to the ``m`` objectives (``None``: all, as they are;
            under :func:`rusopt_mobo.run_mobo`, each divided by its spread).
        constraints: BoTorch outcome constraints, feasible where ``< 0``.
        weights: ``m`` non-negative scalarisation weights, or ``None`` to draw them.
        mc_samples: QMC base samples (default 128).
    """
    sampler = SobolQMCNormalSampler(torch.Size([_mc_samples("qlognparego", mc_samples)]))
    if weights is not None:
        try:
            w = torch.as_tensor(weights, dtype=train_X.dtype).reshape(-1)
        except (TypeError, ValueError, RuntimeError):
            w = torch.tensor([math.nan])
        m = torch.as_tensor(ref_point).numel()
        if w.numel() != m or not bool(torch.isfinite(w).all()) or (w < 0).any() or w.sum() <= 0:
            raise AcquisitionError(
                f"option weights of acquisition 'qlognparego' must be {m} finite non-negative "
                f"numbers, not all zero; got {weights!r}"
            )
        weights = w / w.sum()
    return qLogNParEGO(
        model=model,
        X_baseline=train_X,
        scalarization_weights=weights,
        sampler=sampler,
        objective=objective,
        constraints=constraints,
        prune_baseline=True,
    )


for _name, _factory in (("paper_ei", paper_ei), ("ei", ei), ("logei", logei), ("ucb", ucb)):
    register_acquisition(_name, _factory)
for _name, _factory in (("qlognehvi", qlognehvi), ("qlognparego", qlognparego)):
    register_acquisition(_name, _factory, multi_objective=True)

# The built-in registrations, restored by unregister_acquisition.
_BUILTIN_NAMES: dict[str, tuple[AcquisitionFactory, bool]] = {name: (_REGISTRY[name], name in _MULTI_OBJECTIVE) for name in _REGISTRY}

# Identity, not name: a user who overwrites "ei" with their own factory gets plug-in checks.
_BUILTIN_FACTORIES: tuple[AcquisitionFactory, ...] = (
    paper_ei,
    ei,
    logei,
    ucb,
    qlognehvi,
    qlognparego,
)


def _is_builtin(factory: AcquisitionFactory) -> bool:
    return any(factory is f for f in _BUILTIN_FACTORIES)


def is_builtin_acquisition(name: str) -> bool:
    r"""Whether ``name`` is registered to one of the package's own factories (not a plug-in)."""
    return name in _REGISTRY and _is_builtin(_REGISTRY[name])


def check_acquisition_options(
    name: str, options: Mapping[str, Any], *, multi_objective: bool | None = False
) -> AcquisitionFactory:
    r"""Check that a registered factory accepts these options, before any data exists.

    Args:
        name: a registered acquisition name.
        options: the keyword options meant for its factory.
        multi_objective: require a multi-objective (``True``) or a single-objective (``False``,
            the default: :func:`rusopt_mobo.run_bo` relies on it) acquisition; ``None``
            accepts either.

    Returns:
        The factory.

    Raises:
        AcquisitionError: on an unknown name, an acquisition of the other kind, or options the
            factory's signature does not take.
    """
    if multi_objective is not None and not (isinstance(name, str) and name in _REGISTRY):
        allowed = available_acquisitions(multi_objective=multi_objective)
        raise AcquisitionError(f"unknown acquisition {name!r}; allowed: {', '.join(allowed)}")
    factory = get_acquisition_factory(name)
    if not isinstance(options, Mapping):
        raise AcquisitionError(f"options of acquisition {name!r} must be a mapping; got {type(options).__name__}")
    if multi_objective is not None and is_multi_objective(name) != multi_objective:
        kind = "single-objective" if multi_objective else "multi-objective"
        allowed = available_acquisitions(multi_objective=multi_objective)
        raise AcquisitionError(
            f"acquisition {name!r} is {kind}; this loop needs one of: {', '.join(allowed)}"
        )
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # no signature to inspect (e.g. a C callable): let the call decide
        return factory
    # Placeholders stand in for (model, train_X, train_Y, bounds): only names are checked.
    try:
        signature.bind_partial(None, None, None, None)
    except TypeError:
        raise AcquisitionError(
            f"acquisition {name!r}: its factory must take (model, train_X, train_Y, bounds) "
            f"positionally; its signature is {signature}"
        ) from None
    try:
        signature.bind(None, None, None, None, **options)
    except TypeError as exc:
        params = signature.parameters.values()
        takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)
        accepted = {p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
        unknown = [] if takes_any else sorted(set(options) - accepted)
        if unknown:
            raise AcquisitionError(
                f"acquisition {name!r} does not take option(s) {', '.join(unknown)}"
            ) from None
        raise AcquisitionError(
            f"acquisition {name!r}: its factory cannot be called with (model, train_X, train_Y, "
            f"bounds) and option(s) {', '.join(sorted(options)) or 'none'}: {exc}"
        ) from None
    return factory


def set_pending(acqf: AcquisitionFunction, X_pending: Tensor, name: str) -> None:
    r"""``acqf.set_X_pending(X_pending)``, or a one-line error naming the acquisition.

    A loop with ``q >= 2`` selects its batch greedily and tells each new acquisition the points
    already chosen; BoTorch's analytic acquisitions refuse them.

    Raises:
        AcquisitionError: the acquisition does not take pending points.
        PluginError: its ``set_X_pending`` raised something else.
    """
    try:
        acqf.set_X_pending(X_pending)
    except (UnsupportedError, NotImplementedError) as exc:
        raise AcquisitionError(
            f"acquisition {name!r} does not take pending points, which q >= 2 needs "
            f"(use a Monte Carlo acquisition or q = 1): {one_line(exc)}"
        ) from exc
    except (Exception, SystemExit) as exc:  # a plug-in's own set_X_pending broke
        raise PluginError(f"acquisition {name!r} failed to take pending points: {one_line(exc)}") from exc


def build_acquisition(
    name: str,
    model: Model,
    train_X: Tensor,
    train_Y: Tensor,
    bounds: Tensor,
    **options: Any,
) -> AcquisitionFunction:
    r"""Build a registered acquisition and check the factory contract.

    Args:
        name: a registered name (see :func:`available_acquisitions`).
        model: a fitted model on angles in degrees (``k`` outputs for a multi-objective one).
        train_X: ``n x d`` training angles, degrees.
        train_Y: ``n x 1`` training objective values (``n x k`` outcomes, multi-objective).
        bounds: ``2 x d`` search bounds, degrees.
        **options: passed to the factory.

    Returns:
        The acquisition function.

    Raises:
        AcquisitionError: on an unknown name or options the factory does not take.
        PluginError: if a plug-in factory raises, returns something that is not an
            ``AcquisitionFunction``, or an acquisition that does not map a ``2 x 1 x d`` batch
            of in-bounds points (``2 x q_aug x d`` for a one-shot acquisition, the candidate
            and its fantasy points: :mod:`rusopt_mobo.one_shot`) to a finite, real
            floating-point tensor of shape ``(2,)``.
    """
    factory = check_acquisition_options(name, options, multi_objective=None)
    builtin = _is_builtin(factory)
    if builtin:
        acqf = factory(model, train_X, train_Y, bounds, **options)
    else:
        try:
            acqf = factory(model, train_X, train_Y, bounds, **options)
        # SystemExit too: a plug-in's sys.exit(0) would end a study as if it had succeeded.
        except (Exception, SystemExit) as exc:
            raise PluginError(f"acquisition plug-in {name!r} failed: {one_line(exc)}") from exc
    if not isinstance(acqf, AcquisitionFunction):
        raise PluginError(
            f"acquisition plug-in {name!r} returned {type(acqf).__name__}, "
            "not a botorch AcquisitionFunction"
        )

    if builtin:  # the contract below is for plug-ins; the built-ins meet it by construction
        return acqf
    # Probe the contract at two interior points: q = 1 batch in, one finite value per batch out.
    lo, hi = bounds[0], bounds[1]
    probe = lo + (hi - lo) * torch.tensor([[0.25], [0.75]], dtype=bounds.dtype)
    # A one-shot acquisition (the knowledge gradients) takes the candidate and its fantasies.
    try:
        probe = augmented_batch(acqf, probe.unsqueeze(-2))  # 2 x 1 x d, or 2 x q_aug x d
    except AcquisitionError as exc:  # its get_augmented_q_batch_size, named in the message
        raise PluginError(f"acquisition plug-in {name!r}: {exc}") from exc
    batch = f"2 x {probe.shape[-2]} x d"
    try:
        with torch.no_grad():
            values = acqf(probe)
    except (Exception, SystemExit) as exc:
        raise PluginError(
            f"acquisition plug-in {name!r} failed on a {batch} batch: {one_line(exc)}"
        ) from exc
    if not isinstance(values, Tensor) or tuple(values.shape) != (2,):
        got = (
            f"shape {tuple(values.shape)}" if isinstance(values, Tensor) else type(values).__name__
        )
        raise PluginError(
            f"acquisition plug-in {name!r} returned {got} on a {batch} batch; "
            "expected a tensor of shape (2,)"
        )
    _check_real(values, name, batch)
    if not bool(torch.isfinite(values).all()):
        raise PluginError(
            f"acquisition plug-in {name!r} returned non-finite values {values.tolist()} "
            f"on a {batch} batch of in-bounds points"
        )
    return acqf


def _check_real(values: Tensor, name: str, batch: str) -> None:
    # A bool or complex tensor passes the shape check but breaks the maximiser's topk (a
    # traceback after the initial readings), and an integer one has no gradient to polish on.
    if not values.is_floating_point():
        raise PluginError(
            f"acquisition plug-in {name!r} returned a tensor of dtype {values.dtype} on a {batch} "
            "batch; expected real floating-point values"
        )


class _CheckedPlugin(AcquisitionFunction):
    r"""A plug-in acquisition whose every call is checked against the factory contract.

    :func:`build_acquisition` probes a plug-in on 2 points; the maximiser then calls it on up to
    4096 at once, where a plug-in may still raise, return the wrong shape, a tensor that is not
    real floating point, or ``+inf`` (which would win every maximisation). This wrapper turns each
    into a one-line :class:`~rusopt_mobo.errors.PluginError`; NaN and ``-inf`` read as the worst
    value, as they do for a built-in.
    """

    def __init__(self, acqf: AcquisitionFunction, name: str) -> None:
        super().__init__(model=getattr(acqf, "model", None))
        self.acqf, self.name = acqf, name

    def forward(self, X: Tensor) -> Tensor:
        try:
            values = self.acqf(X)
        except PluginError:
            raise
        except (Exception, SystemExit) as exc:
            raise PluginError(
                f"acquisition plug-in {self.name!r} failed on a {' x '.join(map(str, X.shape))} "
                f"batch: {one_line(exc)}"
            ) from exc
        batch = " x ".join(map(str, X.shape))
        if not isinstance(values, Tensor) or values.shape != X.shape[:-2]:
            got = f"shape {tuple(values.shape)}" if isinstance(values, Tensor) else type(values).__name__
            raise PluginError(
                f"acquisition plug-in {self.name!r} returned {got} on a "
                f"{batch} batch; expected shape {tuple(X.shape[:-2])}"
            )
        _check_real(values, self.name, batch)
        # +inf would win every maximisation wherever it appears (NaN and -inf only lose), so the
        # run would sample there whatever the model says.
        positive_inf = torch.isposinf(values.detach())
        if bool(positive_inf.any()):
            raise PluginError(
                f"acquisition plug-in {self.name!r} returned +inf at {int(positive_inf.sum())} of "
                f"{positive_inf.numel()} points of a {batch} batch; expected finite values"
            )
        return values


class _CheckedOneShotPlugin(_CheckedPlugin, OneShotAcquisitionFunction):
    r""":class:`_CheckedPlugin` for a one-shot plug-in: it stays one-shot for ``optimize_acqf``."""

    def get_augmented_q_batch_size(self, q: int) -> int:
        """The plug-in's ``q_aug``: ``q`` candidates and their fantasy points."""
        return self.acqf.get_augmented_q_batch_size(q)

    def extract_candidates(self, X_full: Tensor) -> Tensor:
        """The plug-in's candidates out of a ``b x q_aug x d`` batch."""
        return self.acqf.extract_candidates(X_full)


def checked_acquisition(acqf: AcquisitionFunction, name: str) -> AcquisitionFunction:
    r"""``acqf`` as the loops maximise it: a plug-in's calls checked, a built-in's as is.

    Args:
        acqf: the acquisition built (and perhaps prior-guided) for ``name``.
        name: its registered name.

    Returns:
        ``acqf`` itself for a built-in; for a plug-in a wrapper that raises
        :class:`~rusopt_mobo.errors.PluginError` when a call raises or returns a shape other than
        the batch shape, itself one-shot when ``acqf`` is.
    """
    if _is_builtin(get_acquisition_factory(name)):
        return acqf
    if is_one_shot(acqf):
        return _CheckedOneShotPlugin(acqf, name)
    return _CheckedPlugin(acqf, name)


_GRID_DEFAULT: dict[int, int] = {1: 1001, 2: 101}
# The refined grid's first level: 1/1000 of the range in 1-D, 1/34 of it a side in 2-D (2.9 %,
# 0.88 deg on the paper's [-15, 15]). In 1-D that is far finer than the smallest length-scale the
# GP may take (2.5 % of the range, models.paper_gp); in 2-D it is a little coarser, so a peak as
# narrow as that bound could fall between the first level's points, and the levels below refine
# only the best five points, down to _REFINE_RESOLUTION (2 levels in 1-D and in 2-D).
# The 1-D grid also decides ties where EI is flat (zero far from the data), and the replica's
# runs, which often meet such plateaus, depend on it: with 401 points instead of 1001 its
# planar in-plane cell (test_accuracy, 5 seeds) went from 2.29 to 3.52 deg through different
# tie-breaks alone.
_GRID_DEFAULT_REFINED: dict[int, int] = {1: 1001, 2: 35}
_GRID_CHUNK = 4096  # points per batched evaluation: bounds memory for 2-D grids
_POLISH_STARTS = 5
# Points per axis of a local grid, spanning +-1 spacing of the level above. Each level costs one
# batched posterior call (2.6 ms of fixed overhead, measured at 50 training points), so 1-D takes wide levels
# (1/20 of the spacing each); 2-D keeps 11 (121 points per candidate).
_REFINE_SIDE: dict[int, int] = {1: 41, 2: 11}
_REFINE_KEEP = 2  # candidates kept after the first refinement level
# Stop refining below this spacing, relative to each axis' range. 2-D stops at 2e-3 (0.06 deg on
# the paper's [-15, 15]; two levels, the last one 0.035 deg apart, far below a pose's
# repeatability): each level there is one posterior call of 242-605 points, 3-5 ms at 50 training
# points (2.6 ms of it fixed GPyTorch overhead), and 1e-5 took 5 levels, 24 ms of a 33 ms
# iteration (the overhead study's 50-point data). 1-D keeps 1e-5: two 41-point levels, and the
# replica's measured cells were taken with it.
_REFINE_RESOLUTION: dict[int, float] = {1: 1e-5, 2: 2e-3}


@contextmanager
def _clamped_variance_quietly() -> Iterator[None]:
    """Silence GPyTorch's "Negative variance values detected" on grid evaluations.

    A dense grid puts points on (or within rounding of) the training inputs, where a GP with little
    noise has a posterior variance of about zero, and round-off makes it slightly negative. GPyTorch
    clamps it to 1e-10 and warns. The clamp is the right value there, and a full
    ``reproduce_paper`` run printed the warning 39 times from its workers.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Negative variance values detected", category=NumericalWarning)
        yield


def _refine_on_grids(acqf: AcquisitionFunction, bounds: Tensor, points: Tensor, values: Tensor, spacing: Tensor) -> Tensor:
    """Refine the best grid points on ever finer local grids (each level 1/20 of the spacing
    above in 1-D, 1/5 in 2-D) until the spacing is below ``_REFINE_RESOLUTION[d]`` of the range;
    returns the best point seen."""
    d = bounds.shape[-1]
    side = _REFINE_SIDE[d]
    offsets = torch.cartesian_prod(*[torch.linspace(-1.0, 1.0, side, dtype=bounds.dtype)] * d).reshape(-1, d)
    best_x, best_value = points[0], values[0]
    floor = _REFINE_RESOLUTION[d] * (bounds[1] - bounds[0])
    while bool((spacing > floor).any()):
        local = (points.unsqueeze(-2) + offsets * spacing).reshape(-1, d)
        local = torch.maximum(torch.minimum(local, bounds[1]), bounds[0])
        with torch.no_grad(), _clamped_variance_quietly():
            v = torch.cat([acqf(chunk.unsqueeze(-2)) for chunk in local.split(_GRID_CHUNK)])
        v = torch.nan_to_num(v, nan=-math.inf)
        top = v.topk(min(_REFINE_KEEP, local.shape[0])).indices
        points, values = local[top], v[top]
        if values[0] > best_value:
            best_x, best_value = points[0], values[0]
        spacing = spacing * 2.0 / (side - 1)
    return best_x.detach().clone()


def _grid(bounds: Tensor, points_per_axis: int) -> Tensor:
    axes = [
        torch.linspace(float(lo), float(hi), points_per_axis, dtype=bounds.dtype)
        for lo, hi in zip(bounds[0], bounds[1])
    ]
    return torch.cartesian_prod(*axes).reshape(-1, bounds.shape[-1])  # N x d


def maximize_acquisition(
    acqf: AcquisitionFunction,
    bounds: Tensor,
    *,
    grid_points: int | None = None,
    seed: int = 0,
    refine: str = "grid",
) -> Tensor:
    r"""The point in the bounds that maximises a ``q = 1`` acquisition.

    In 1-D and 2-D a dense grid is evaluated (batched, without gradients) and its best few
    points are refined: by default (``refine="grid"``) on ever finer local grids around them
    (each level 1/20 of the previous spacing in 1-D with 41 points, 1/5 in 2-D with 11 a side,
    until the spacing is 1e-5 of the range in 1-D, 2e-3 in 2-D; no gradients, so it also refines acquisitions
    without autograd, at a fraction of the cost of L-BFGS restarts), or
    (``refine="polish"``) by ``optimize_acqf`` (L-BFGS-B within the bounds; skipped if the
    acquisition has no gradient). A grid is exact
    enough at these dimensions and robust where EI is flat: gradient restarts from random
    points stall on EI's zero plateaus, a grid does not. Ties on the grid (a flat acquisition)
    are broken at random from ``seed``. For ``d > 2``, ``optimize_acqf`` runs with 8 restarts
    from 256 raw samples drawn under ``seed``. A one-shot acquisition (a knowledge gradient) is
    maximised jointly with its fantasy points by
    :func:`rusopt_mobo.one_shot.maximize_one_shot` in any dimension, and ``grid_points`` and
    ``refine`` do not apply to it.

    Args:
        acqf: an acquisition mapping ``b x 1 x d`` points to ``b`` values (a one-shot one:
            ``b x q_aug x d``, the candidate and its fantasy points).
        bounds: ``2 x d`` bounds, the acquisition's input units (degrees here).
        grid_points: points per axis of the first grid (default 1001 in 1-D and 35 in 2-D with
            ``refine="grid"``; 1001 and 101 with ``"polish"``); ignored for ``d > 2``.
        seed: seeds the tie-break and ``optimize_acqf``'s raw samples; the global RNG is
            restored afterwards.
        refine: ``"grid"`` or ``"polish"`` (see above).

    Returns:
        A ``d`` tensor, the best point found.

    Raises:
        InvalidArgumentError: if ``grid_points < 2`` or ``refine`` is unknown.
        PluginError: a one-shot plug-in (checked by :func:`checked_acquisition`) whose
            maximisation failed, or a plug-in with no finite value on the whole grid;
            :class:`AcquisitionError` for a bare one-shot acquisition.
    """
    if refine not in ("grid", "polish"):
        raise InvalidArgumentError(f"refine must be 'grid' or 'polish'; got {refine!r}")
    d = bounds.shape[-1]
    if is_one_shot(acqf):
        plugin = acqf if isinstance(acqf, _CheckedPlugin) else None
        try:
            return maximize_one_shot(acqf, bounds, seed=seed, base=None if plugin is None else plugin.acqf)
        except RusoptError:
            raise
        except (Exception, SystemExit) as exc:
            # BoTorch's knowledge-gradient initial conditions call the bare acquisition (they
            # read its attributes), so a plug-in's failure there does not pass the wrapper.
            if plugin is not None:
                raise PluginError(
                    f"one-shot acquisition plug-in {plugin.name!r} could not be maximised: {one_line(exc)}"
                ) from exc
            if isinstance(exc, SystemExit):
                raise
            raise AcquisitionError(
                f"one-shot acquisition {type(acqf).__name__} could not be maximised: {one_line(exc)}"
            ) from exc
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        if d > 2:
            candidate, _ = optimize_acqf(acqf, bounds, q=1, num_restarts=8, raw_samples=256)
            return candidate.detach().reshape(d)

        default = _GRID_DEFAULT_REFINED[d] if refine == "grid" else _GRID_DEFAULT[d]
        n_axis = default if grid_points is None else check_int("grid_points", grid_points, 2)
        grid = _grid(bounds, n_axis)
        # A seeded shuffle makes ties (flat regions) resolve at random, not at the lower bound.
        grid = grid[torch.randperm(grid.shape[0])]
        with torch.no_grad(), _clamped_variance_quietly():
            values = torch.cat(
                [acqf(chunk.unsqueeze(-2)) for chunk in grid.split(_GRID_CHUNK)]
            )
        values = torch.nan_to_num(values, nan=-math.inf)
        if isinstance(acqf, _CheckedPlugin) and not bool(torch.isfinite(values).any()):
            # Nothing ranks one point above another: the "best" would be the shuffle's pick.
            raise PluginError(
                f"acquisition plug-in {acqf.name!r} returned NaN or -inf at every one of the "
                f"{grid.shape[0]} grid points; expected finite values somewhere in the bounds"
            )
        k = min(_POLISH_STARTS, grid.shape[0])
        top = values.topk(k).indices
        best_x, best_value = grid[top[0]], values[top[0]]
        if refine == "grid":
            return _refine_on_grids(acqf, bounds, grid[top], values[top], (bounds[1] - bounds[0]) / (n_axis - 1))

        try:
            with warnings.catch_warnings():
                # A failed polish is harmless: the grid's best point stands.
                warnings.simplefilter("ignore", OptimizationWarning)
                warnings.simplefilter("ignore", RuntimeWarning)
                candidate, value = optimize_acqf(
                    acqf,
                    bounds,
                    q=1,
                    num_restarts=k,
                    batch_initial_conditions=grid[top].unsqueeze(-2),
                    retry_on_optimization_warning=False,
                )
        except RuntimeError:
            # No gradient to follow (a piecewise-constant acquisition, or a plug-in that
            # computes without autograd): the grid point is the answer.
            return best_x.clone()
        candidate = candidate.detach().reshape(d)
        value = value.detach().reshape(())
        if torch.isfinite(value) and value >= best_value:
            return candidate
        return best_x.clone()
