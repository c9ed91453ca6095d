"""POMCP's parameters and the names that select the paper's variants.

Each table maps a paper name to the id the search kernel reads; the command line and the
reports take their choices from these tables, so a name is defined here once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from planners.beliefs.exact_filter import DEFAULT_N_STATES
from planners.beliefs.registry import BELIEFS
from planners.policy_config import (
    CommandOption,
    CommandParameter,
    PolicyConfig,
    command_option,
    compact,
)
from planners.pomcp import search_kernel as sk
from planners.pomcp.paper import paper_configuration

#: exploration strategy -> the entropy bonus it applies (dfES and rrES apply none)
EXPLORATION = {"dfES": sk.BONUS_NONE, "rrES": sk.BONUS_NONE, "chES": sk.BONUS_COMPLETE,
               "thES": sk.BONUS_TREE, "ehES": sk.BONUS_END, "fhES": sk.BONUS_FIRST}
ROLLOUTS = {"rRS": sk.R_RANDOM, "stRS": sk.R_SAMPLED, "dnRS": sk.R_NEAREST,
            "snRS": sk.R_STOCH_NEAREST, "dpRS": sk.R_PROBABLE, "spRS": sk.R_SAMPLE_PROBABLE}
ROLLOUT_ACTIONS = {"bRA": sk.A_BEST, "sRA": sk.A_STOCH}
#: the exploration strategies that add an entropy bonus (they read ``entropy``)
ENTROPY_STRATEGIES = tuple(name for name, bonus in EXPLORATION.items()
                           if bonus != sk.BONUS_NONE)
OBJECTIVES = ("discounted", "deadline")
#: the entropies the entropy strategies read: of the target marginal, of the whole belief
ENTROPIES = ("gH", "bH")
#: how a new leaf is valued: by a rollout (the paper's), or by its belief's candidate tour
LEAVES = ("rollout", "tour")
#: the search depth the paper states (small, Table 1)
PAPER_DEPTH = 14
#: ``max_depth``'s default: :data:`PAPER_DEPTH` for the paper's discounted objective, the
#: steps the episode has left for the deadline (a search that stops short of the deadline
#: cannot see its cost)
DEPTH_BY_OBJECTIVE = "by objective"


@dataclass(frozen=True)
class POMCPConfig(PolicyConfig):
    """POMCP's parameters, with the paper's defaults where it gives them.

    Attributes:
        simulations: simulations per real step (paper: 1000 or 100).
        max_depth: depth of a simulation, tree and rollout together; None: the steps the
            episode has left. Default (:data:`DEPTH_BY_OBJECTIVE`): the paper's 14 for the
            discounted objective, the steps left for the deadline.
        discount: discount of the simulated return (not given by the paper; 0.95).
        ucb_c: UCB1 exploration constant (rewards lie in [0, 1]; 1).
        exploration: ``dfES`` (task reward only), ``rrES`` (+``responder_reward`` per
            simulated responder sighting), ``chES`` (-weight * H at every simulated step),
            ``thES`` (in the tree only), ``ehES`` (at the last tree step only), ``fhES``
            (after the first tree step only).
        responder_reward: the rrES bonus (paper: 0.1).
        entropy: ``gH`` or ``bH`` for the entropy strategies.
        entropy_weight: weight of -H in the entropy strategies (paper: 0.2).
        rollout: ``rRS``, ``stRS``, ``dnRS``, ``snRS``, ``dpRS``, ``spRS``.
        rollout_action: ``bRA`` (best move) or ``sRA`` (stochastic, by 1/distance).
        belief: ``cF``, ``aF`` or ``particles``.
        belief_params: the belief's own parameters, e.g. ``{"n_states": 20}``.
        node_belief_tolerance: tree nodes' beliefs (not the drone's own, which stays exact)
            drop the predicted states that hold less than this fraction of their target's
            mass, the rest renormalised: most predicted states are that improbable, and the
            node beliefs shrink by half (0: exact; 1e-4).
        time_budget_ms: if set, simulate for this long per step instead of a count.
        root_samples: states drawn from the belief per step (cycled through by simulations).
        assumed_models: the drone's responder models (names or config dicts, one per
            responder); None: the ones the episode's setup gives.
        objective: ``discounted`` (the paper's: reward 1 for finding the target, discounted)
            or ``deadline`` (what ``run`` reports: every step costs, failing at the step
            limit costs ``failure_penalty`` more, undiscounted; rewards are scaled by the
            limit plus the penalty, so they lie in [-1, 0]). With ``deadline`` a simulation
            ends at the step limit, or at ``max_depth`` if that comes first (then without
            the penalty).
        failure_penalty: the cost of failing, in steps, for ``deadline`` (None: the step
            limit, so failing costs twice the limit).
        harm_cost: with hazards, what one harm costs, in steps to the survivor: a simulated
            responder's step into a cell the simulated drone has not sensed costs it times the
            cell's hazard probability (0: the survivor alone, the paper's).
        leaf: how a new leaf is valued: ``rollout`` (the paper's: by the rollout policy) or
            ``tour`` (by the belief at the leaf: the return of touring the candidates it still
            allows, most weight per step first, under the objective; no rollout).
    """

    simulations: int = field(default=1000, metadata=command_option(
        "POMCP simulations per step (default: the paper's for the scenario, 1000 on small, "
        "100 elsewhere).", flag="--sims", minimum=1, scenario_default=True))
    max_depth: int | str | None = field(default=DEPTH_BY_OBJECTIVE, metadata=command_option(
        "POMCP simulation depth (default: the paper's for the scenario, 14, or the step "
        "limit on large and cross; the steps left for the deadline objective).",
        flag="--depth", minimum=1, scenario_default=True))
    discount: float = 0.95
    ucb_c: float = field(default=1.0, metadata=command_option(
        "POMCP's UCB1 constant (about 0.1 suits --objective deadline).", minimum=0))
    exploration: str = field(default="dfES", metadata=command_option(
        "POMCP's exploration strategy (default: the paper's for the scenario, dfES on "
        "small, chES on large and cross, ehES elsewhere).", flag="--strategy",
        choices=tuple(EXPLORATION), scenario_default=True))
    responder_reward: float = 0.1
    entropy: str = field(default="gH", metadata=command_option(
        "The entropy the entropy strategies read (default: the paper's for the scenario, "
        "gH).", choices=ENTROPIES, scenario_default=True))
    entropy_weight: float = 0.2
    rollout: str = field(default="rRS", metadata=command_option(
        "POMCP's rollout policy (default: the paper's for the scenario, rRS on the grids, "
        "snRS elsewhere).", choices=tuple(ROLLOUTS), scenario_default=True))
    rollout_action: str = field(default="bRA", metadata=command_option(
        "The rollout's action rule (default: the paper's for the scenario, bRA).",
        choices=tuple(ROLLOUT_ACTIONS), scenario_default=True))
    belief: str = field(default="cF", metadata=command_option(
        "POMCP's belief (default: the paper's for the scenario, cF).",
        choices=tuple(BELIEFS), scenario_default=True))
    belief_params: dict[str, Any] = field(default_factory=dict)
    node_belief_tolerance: float = field(default=1e-4, metadata=command_option(
        "Tree nodes' beliefs drop predicted states under this fraction of their target's "
        "mass (0: exact; the drone's own belief stays exact).", minimum=0.0, maximum=1.0,
        max_open=True))
    time_budget_ms: float | None = field(default=None, metadata=command_option(
        "Plan for this long per step instead of --sims simulations.", minimum=0,
        min_open=True))
    root_samples: int = 1024
    assumed_models: tuple[str | dict, ...] | None = None
    objective: str = field(default="discounted", metadata=command_option(
        "POMCP's objective: the paper's discounted reward, or the steps to find the target "
        "with a failure penalty at the step limit.", choices=OBJECTIVES))
    failure_penalty: float | None = None
    harm_cost: float = field(default=0.0, metadata=command_option(
        "What one harm costs, in steps, when POMCP plans for the responders' safety too "
        "(with hazards; 0: the survivor alone).", minimum=0))
    leaf: str = field(default="rollout", metadata=command_option(
        "How POMCP values a new leaf: a rollout, or the belief's candidate tour.",
        choices=LEAVES))

    labelled: ClassVar[tuple[str, ...]] = ("exploration", "simulations", "time_budget_ms")
    #: parameters whose value alone names them in a label (others read ``key=value``)
    SELF_NAMING: ClassVar[tuple[str, ...]] = ("entropy", "rollout", "rollout_action", "belief",
                                              "objective", "leaf")

    def simulations_per_step(self) -> int | None:
        return None if self.time_budget_ms is not None else self.simulations

    def label(self, name: str, given: Mapping[str, Any], varying: Sequence[str] = ()) -> str:
        """The exploration strategy and the budget (``chES 1000``, ``chES 10ms``), then the
        parameters in ``varying`` (``dfES 1000 dpRS aF``, ``dfES 1000 max_depth=20``)."""
        budget = f"{self.time_budget_ms:g}ms" if self.time_budget_ms is not None else \
            str(self.simulations)
        values = dataclasses.asdict(self)
        return " ".join([self.exploration, budget,
                         *(str(values[k]) if k in self.SELF_NAMING else
                           f"{k}={compact(values[k])}" for k in varying)])

    def report_columns(self) -> dict[str, Any]:
        return {"simulations": self.simulations, "exploration": self.exploration,
                "entropy": self.entropy if self.exploration in ENTROPY_STRATEGIES else "-",
                "rollout": self.rollout, "rollout_action": self.rollout_action,
                "belief": self.belief}

    #: ``--n-states``: the aF belief's N_s, handed on in ``belief_params``
    N_STATES_OPTION: ClassVar[CommandParameter] = CommandParameter(
        "n_states", CommandOption("N_s of the aF belief.", minimum=1), DEFAULT_N_STATES, int)

    @classmethod
    def command_parameters(cls) -> list[CommandParameter]:
        return [*super().command_parameters(), cls.N_STATES_OPTION]

    @classmethod
    def command_entry(cls, given: Mapping[str, Any], scenario: str) -> dict[str, Any]:
        """The paper's configuration for ``scenario`` under the objective asked for
        (:func:`~planners.pomcp.paper_configuration`), the options given replacing their
        part of it; ``--n-states`` goes to the aF belief's parameters."""
        given = dict(given)
        n_states = given.pop("n_states", DEFAULT_N_STATES)
        entry = {**paper_configuration(scenario, given.get("objective", cls.objective)),
                 **given}
        if entry["belief"] == "aF":
            entry["belief_params"] = {"n_states": n_states}
        return entry

    @property
    def tree_beliefs(self) -> bool:
        """Whether tree nodes carry beliefs (entropy strategies, dpRS, spRS, tour leaves)."""
        return EXPLORATION.get(self.exploration) not in (None, sk.BONUS_NONE) or \
            self.rollout in ("dpRS", "spRS") or self.leaf == "tour"

    @property
    def n_states(self) -> int:
        """The truncation N_s of tree-node beliefs (0: exact)."""
        return int(self.belief_params.get("n_states", DEFAULT_N_STATES)) \
            if self.belief == "aF" else 0

    def __post_init__(self) -> None:
        def fail(name: str, value: object, allowed: str) -> None:
            raise ValueError(f"POMCP {name}={value!r}: {allowed}")

        if isinstance(self.simulations, bool) or not isinstance(self.simulations, int) or \
                self.simulations < 1:
            fail("simulations", self.simulations, "must be a positive integer")
        if self.max_depth == DEPTH_BY_OBJECTIVE:
            object.__setattr__(self, "max_depth",
                               PAPER_DEPTH if self.objective == "discounted" else None)
        depth = self.max_depth
        if depth is not None and (isinstance(depth, bool) or not isinstance(depth, int)
                                  or depth < 1):
            fail("max_depth", depth, "must be a positive integer or None (the steps left)")
        if self.leaf not in LEAVES:
            fail("leaf", self.leaf, f"must be one of {', '.join(LEAVES)}")
        if self.objective not in OBJECTIVES:
            fail("objective", self.objective, f"must be one of {', '.join(OBJECTIVES)}")
        penalty = self.failure_penalty
        if penalty is not None and (isinstance(penalty, bool) or
                                    not isinstance(penalty, int | float) or not penalty >= 0):
            fail("failure_penalty", penalty, "must be a number >= 0 or None")
        if not 0.0 < self.discount <= 1.0:
            fail("discount", self.discount, "must be in (0, 1]")
        if self.ucb_c < 0:
            fail("ucb_c", self.ucb_c, "must be >= 0")
        if self.exploration not in EXPLORATION:
            fail("exploration", self.exploration, f"must be one of {', '.join(EXPLORATION)}")
        if self.entropy not in ENTROPIES:
            fail("entropy", self.entropy, f"must be one of {', '.join(ENTROPIES)}")
        if self.rollout not in ROLLOUTS:
            fail("rollout", self.rollout, f"must be one of {', '.join(ROLLOUTS)}")
        if self.rollout_action not in ROLLOUT_ACTIONS:
            fail("rollout_action", self.rollout_action,
                 f"must be one of {', '.join(ROLLOUT_ACTIONS)}")
        if self.belief not in BELIEFS:
            fail("belief", self.belief, f"must be one of {', '.join(BELIEFS)}")
        if self.tree_beliefs and self.belief == "particles":
            fail("belief", self.belief, f"{self.exploration}/{self.rollout} read the belief at "
                 "tree nodes, which needs a filter: cF or aF")
        tolerance = self.node_belief_tolerance
        if isinstance(tolerance, bool) or not isinstance(tolerance, int | float) or \
                not 0.0 <= tolerance < 1.0:
            fail("node_belief_tolerance", tolerance, "must be a number in [0, 1)")
        cost = self.harm_cost
        if isinstance(cost, bool) or not isinstance(cost, int | float) or not cost >= 0:
            fail("harm_cost", cost, "must be a number >= 0")
        if self.time_budget_ms is not None and not self.time_budget_ms > 0:
            fail("time_budget_ms", self.time_budget_ms, "must be positive")
        if self.root_samples < 1:
            fail("root_samples", self.root_samples, "must be positive")
