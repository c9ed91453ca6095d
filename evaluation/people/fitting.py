"""Which responder model explains the people who played (``airsar fit``).

The trajectories are the responder slots people played (``airsar play --role responder``),
read from the results store, finished and abandoned episodes alike (an abandoned episode is
data as far as it went). Each model is fitted by maximum likelihood over the parameters it
frees (``fit_params``; hidden modes summed out exactly), on all people together and, if
asked, on each person alone, and ranked by AIC (2k - 2 log L) or BIC (k ln n - 2 log L, n the
steps). A step the person timed out on is a stay, as in the episode. A model that cannot
produce some recorded step scores -inf (``impossible`` counts those trajectories); the same
model with lapses (:class:`responders.Lapse`) can, at the price of one parameter.
"""

from __future__ import annotations

import json
import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from airsar_marl import Scenario, WorldState
from evaluation.results.store import ResultsStore
from evaluation.specification.scenarios import load_scenario
from responders import (
    Lapse,
    ResponderModel,
    fit_scenarios,
    from_config,
    model_label,
    trajectory_log_likelihood,
)

DEFAULT_MODELS = ("goal_seeker", "noisy_rational", "lazy", "hesitant", "random_walk")
CRITERIA = ("aic", "bic")


@dataclass(frozen=True)
class HumanTrajectory:
    """One responder's path as a person played it, with the target they believed in."""

    participant: str
    episode: str
    scenario: Scenario
    nodes: tuple[Hashable, ...]
    target: Hashable


def human_trajectories(store: ResultsStore, experiment: str = "play"
                       ) -> list[HumanTrajectory]:
    """Every responder trajectory a person played in ``experiment``."""
    frame = store.frame(experiment, statuses=("ok", "abandoned"))
    out = []
    for row in frame.itertuples():
        config = json.loads(row.config)
        play = config.get("play") or {}
        if play.get("role") != "responder" or not isinstance(row.trajectory, str):
            continue
        states = json.loads(row.trajectory)
        if not states:
            continue
        scenario = load_scenario(config["scenario"])
        nodes = scenario.tables.nodes
        slot = int(play["slot"])
        decoded = [WorldState.decode(s) for s in states]
        out.append(HumanTrajectory(
            play["participant"], f"{row.experiment}:{row.config_hash}:{row.trial}", scenario,
            tuple(nodes[s.responders[slot]] for s in decoded), nodes[decoded[0].believed[slot]]))
    return out


def _estimate(name: str, value: float, stderr: float) -> str:
    """A fitted parameter with its standard error, or, where the likelihood does not pin it
    down (an infinite or undefined error), said in words."""
    if math.isfinite(stderr):
        return f"{name}={value:.3f}±{stderr:.3f}"
    return f"{name}={value:.3f} (not identified by these trajectories)"


def fit_table(trajectories: Sequence[HumanTrajectory],
              models: Sequence[str | dict | ResponderModel],
              criterion: str = "aic") -> tuple[pd.DataFrame, list[dict[str, Any]]]:
    """One row per model: log-likelihood, fitted parameters and standard errors, k, AIC,
    BIC and the difference to the best by ``criterion``; and each model's fitted config,
    best first."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if not trajectories:
        raise ValueError("no trajectories to fit")
    groups: dict[int, tuple[Scenario, list]] = {}
    for t in trajectories:
        groups.setdefault(id(t.scenario), (t.scenario, []))[1].append((t.nodes, t.target))
    rows, configs = [], []
    for spec in models:
        model = from_config(spec)
        result = fit_scenarios(model, list(groups.values()), model.fit_params)
        impossible = sum(
            not math.isfinite(trajectory_log_likelihood(result.model, t.scenario, t.nodes,
                                                        t.target)) for t in trajectories)
        k, n, ll = len(model.fit_params), max(result.n_steps, 1), result.log_likelihood
        rows.append({
            "model": model_label(model.config()), "trajectories": len(trajectories),
            "steps": result.n_steps, "log_lik": ll, "k": k,
            "params": ", ".join(_estimate(p, v, result.stderr[p])
                                for p, v in result.params.items()) or "-",
            "aic": 2 * k - 2 * ll, "bic": k * math.log(n) - 2 * ll,
            "impossible": impossible})
        configs.append({"config": result.model.config(), "params": result.params,
                        "stderr": result.stderr})
    table = pd.DataFrame(rows)
    best = table[criterion].min()
    table[f"d_{criterion}"] = table[criterion] - best if math.isfinite(best) else math.nan
    order = table.sort_values(criterion, kind="stable").index
    return table.loc[order].reset_index(drop=True), [configs[i] for i in order]


def fit_people(store_path: str, experiment: str = "play",
               models: Sequence[str | dict | ResponderModel] = DEFAULT_MODELS,
               per_participant: bool = False, criterion: str = "aic", lapses: bool = False
               ) -> tuple[pd.DataFrame, dict[str, dict[str, Any]]]:
    """The ranking over everybody (``participant`` = ``all``) and, with ``per_participant``,
    over each person; and the best model's config for everybody (key ``all``) and each
    person. ``lapses`` also fits each model with lapses (:class:`responders.Lapse`)."""
    models = [from_config(m) for m in models]  # unknown models are refused before any work
    if lapses:
        models += [Lapse(m) for m in models if not isinstance(m, Lapse)]
    with ResultsStore(store_path) as store:
        trajectories = human_trajectories(store, experiment)
    if not trajectories:
        raise ValueError(f"{store_path}: no responder trajectories played by people in "
                         f"experiment {experiment!r} (airsar play --role responder records "
                         "them)")
    scopes = {"all": trajectories}
    if per_participant:
        for person in sorted({t.participant for t in trajectories}):
            scopes[person] = [t for t in trajectories if t.participant == person]
    tables, best = [], {}
    for scope, chosen in scopes.items():
        table, configs = fit_table(chosen, models, criterion)
        tables.append(table.assign(participant=scope))
        if math.isfinite(table[criterion].iloc[0]):
            best[scope] = configs[0]["config"]
    table = pd.concat(tables, ignore_index=True)
    return table[["participant", *[c for c in table.columns if c != "participant"]]], best
