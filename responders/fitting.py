"""Likelihood of recorded responder trajectories under a model, and maximum-likelihood fits.

A trajectory is the sequence of nodes one responder occupied, one per step, together with the
target it believed in. Hidden modes are summed out exactly with the forward algorithm over the
compiled tables, so what is fitted is the model the drone simulates.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from airsar_marl import Scenario
from responders.base import ResponderModel, target_index
from responders.registry import from_config

Node = Hashable
Trajectory = tuple[Sequence[Node], Node]

#: Search bounds of continuous parameters (a probability stays off 0 and 1, where the
#: likelihood of a noisy trajectory can vanish).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "p_still": (1e-4, 1 - 1e-4), "p_direct": (1e-4, 1 - 1e-4), "p_back": (1e-4, 1 - 1e-4),
    "gamma": (1e-4, 1 - 1e-4), "beta": (1e-3, 50.0), "epsilon": (1e-4, 1 - 1e-4),
}


def trajectory_log_likelihood(model: ResponderModel, scenario: Scenario,
                              nodes: Sequence[Node], target: Node) -> float:
    """log P(nodes[1:] | nodes[0], target) under ``model`` (``-inf`` if impossible)."""
    if len(nodes) == 0:
        raise ValueError("a trajectory needs at least its start node")
    tb = scenario.tables
    for t, node in enumerate(nodes):
        if node not in tb.index:
            raise ValueError(f"trajectory step {t}: {node!r} is not a node of scenario "
                             f"{scenario.name!r}")
    compiled = model.compile(scenario)
    k = target_index(scenario, target)
    alpha = np.zeros(compiled.n_modes)
    for m, p in model.initial_modes(scenario, nodes[0], target).items():
        alpha[m] = p
    total = 0.0
    for here, there in itertools.pairwise(nodes):
        i, j = tb.index[here], tb.index[there]
        nxt = np.zeros_like(alpha)
        for m in np.flatnonzero(alpha > 0):
            hits = (compiled.next_node[k, m, i] == j) & (compiled.prob[k, m, i] > 0)
            np.add.at(nxt, compiled.next_mode[k, m, i, hits],
                      alpha[m] * compiled.prob[k, m, i, hits])
        norm = float(nxt.sum())
        if norm <= 0.0:
            return -math.inf
        total += math.log(norm)
        alpha = nxt / norm
    return total


def log_likelihood(model: ResponderModel, scenario: Scenario,
                   trajectories: Iterable[Trajectory]) -> float:
    """Sum of :func:`trajectory_log_likelihood` over ``(nodes, believed target)`` pairs."""
    return sum(trajectory_log_likelihood(model, scenario, nodes, target)
               for nodes, target in trajectories)


@dataclass(frozen=True)
class FitResult:
    """A maximum-likelihood fit: the fitted model, its parameters, the log-likelihood and
    standard errors from the observed information (inverse Hessian of -log L)."""

    model: ResponderModel
    params: dict[str, float]
    log_likelihood: float
    stderr: dict[str, float]
    n_steps: int


def fit(model: ResponderModel | str | Mapping[str, object], scenario: Scenario,
        trajectories: Iterable[Trajectory], params: Sequence[str],
        bounds: Mapping[str, tuple[float, float]] | None = None) -> FitResult:
    """Fit the continuous ``params`` of ``model`` (others stay as given) by maximum likelihood.

    ``model`` gives the starting point and the fixed parameters.
    """
    return fit_scenarios(model, [(scenario, trajectories)], params, bounds)


def fit_scenarios(model: ResponderModel | str | Mapping[str, object],
                  groups: Sequence[tuple[Scenario, Iterable[Trajectory]]],
                  params: Sequence[str],
                  bounds: Mapping[str, tuple[float, float]] | None = None) -> FitResult:
    """:func:`fit` to trajectories recorded on several scenarios (``(scenario, trajectories)``
    pairs): one set of parameters for all. With no ``params`` the model is scored as it is.
    Where no parameter values explain every trajectory the log-likelihood is ``-inf``."""
    base = from_config(model)
    data = [(scenario, [(list(nodes), target) for nodes, target in trajectories])
            for scenario, trajectories in groups]
    if not any(trajectories for _, trajectories in data):
        raise ValueError("fit needs at least one trajectory")
    start = [_parameter(base, name) for name in params]
    limits = [(bounds or {}).get(name, DEFAULT_BOUNDS.get(name.rsplit(".", 1)[-1],
                                                          (-np.inf, np.inf)))
              for name in params]
    n_steps = sum(len(nodes) - 1 for _, trajectories in data for nodes, _ in trajectories)

    def with_values(x: Sequence[float]) -> ResponderModel:
        return _replaced(base, {n: float(v) for n, v in zip(params, x, strict=True)})

    def total(x: Sequence[float]) -> float:
        candidate = with_values(x)
        return sum(log_likelihood(candidate, scenario, trajectories)
                   for scenario, trajectories in data)

    if not params:
        return FitResult(base, {}, total([]), {}, n_steps)

    def neg_ll(x: np.ndarray) -> float:
        ll = total(x)
        return 1e12 if not math.isfinite(ll) else -ll

    x0 = np.clip(start, [lo for lo, _ in limits], [hi for _, hi in limits])
    result = minimize(neg_ll, x0, method="L-BFGS-B", bounds=limits)
    best = result.x
    ll = total(best)
    stderr = dict.fromkeys(params, math.inf)
    if math.isfinite(ll):
        try:
            cov = np.linalg.inv(_hessian(neg_ll, best, limits))
            stderr = {n: float(math.sqrt(cov[i, i])) if cov[i, i] > 0 else math.inf
                      for i, n in enumerate(params)}
        except np.linalg.LinAlgError:
            pass
    return FitResult(with_values(best), {n: float(v) for n, v in zip(params, best, strict=True)},
                     ll, stderr, n_steps)


def _parameter(model: ResponderModel, name: str) -> float:
    """The value of continuous parameter ``name`` (``base.p_still``: of the model inside)."""
    head, _, rest = name.partition(".")
    known = model.params()
    inner = getattr(model, head, None) if rest else None
    if rest and isinstance(inner, ResponderModel):
        return _parameter(inner, rest)
    if rest or head not in known or isinstance(known[head], bool) or \
            not isinstance(known[head], (int, float)):
        raise ValueError(f"{model.name} has no continuous parameter {name!r}; its "
                         f"parameters: {', '.join(known)}")
    return float(known[head])


def _replaced(model: ResponderModel, values: Mapping[str, float]) -> ResponderModel:
    """``model`` with ``values`` (names as in :func:`_parameter`) put in."""
    own = {n: v for n, v in values.items() if "." not in n}
    inner: dict[str, dict[str, float]] = {}
    for name, v in values.items():
        if "." in name:
            head, rest = name.split(".", 1)
            inner.setdefault(head, {})[rest] = v
    own.update({head: _replaced(getattr(model, head), sub) for head, sub in inner.items()})
    return dataclasses.replace(model, **own)


def _hessian(f, x: np.ndarray, limits: Sequence[tuple[float, float]]) -> np.ndarray:
    """Central-difference Hessian, with steps kept inside the bounds."""
    n = len(x)
    steps = np.array([1e-4 * max(1.0, abs(v)) for v in x])
    for i, (lo, hi) in enumerate(limits):
        steps[i] = max(min(steps[i], (x[i] - lo) / 2, (hi - x[i]) / 2), 1e-7)
    h = np.zeros((n, n))
    f0 = f(x)
    for i in range(n):
        for j in range(i, n):
            ei, ej = np.eye(n)[i] * steps[i], np.eye(n)[j] * steps[j]
            if i == j:
                h[i, i] = (f(x + ei) - 2 * f0 + f(x - ei)) / steps[i] ** 2
            else:
                h[i, j] = h[j, i] = (f(x + ei + ej) - f(x + ei - ej) - f(x - ei + ej)
                                     + f(x - ei - ej)) / (4 * steps[i] * steps[j])
    return h
