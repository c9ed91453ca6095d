"""The paper's POMCP configuration for an environment: what ``--policy pomcp`` plays where no
POMCP option is given (the options given replace their part of it).

The paper gives its settings per environment, and not all of them:

- ``small`` (SE): Table 1's best, dfES with 1000 simulations and the search 14 steps deep (the
  only depth the paper states); the rollout is POMCP's standard random one (``rRS``), which
  the paper does not change there.
- ``large`` (LE) and ``cross`` (CE): the paper's text, "with the big environment and 100
  samples per action the best performance are achieved by the chES"; it gives no depth, and
  the search here is as deep as the step limit (40): 14 steps deep, chES found the target in
  fewer episodes on ``large`` (see the benchmarks page).
- ``building`` and every other scenario (the rooms of ``random64``, map files, your own
  graphs): the best row of the paper's building table, the complete filter ``cF`` with the
  ``snRS`` rollout, ``bRA`` moves, ``ehES`` and ``gH``, 100 simulations, 14 steps deep.

``POMCPConfig()`` itself holds Table 1's settings, so ``make_policy("pomcp")`` in code, or an
experiment file's ``{name: pomcp}``, is the ``small`` configuration on any scenario. The depths
are the paper's, for its discounted objective: under the deadline objective the search runs to
the deadline (see :class:`~planners.pomcp.POMCPConfig`'s ``max_depth``).
"""

from __future__ import annotations

from typing import Any

#: Table 1's best (1000 simulations), the paper's small environment
TABLE_1_BEST: dict[str, Any] = {"simulations": 1000, "max_depth": 14, "exploration": "dfES",
                                "rollout": "rRS", "rollout_action": "bRA", "belief": "cF"}
#: the paper's finding on its large environment (100 simulations)
LARGE_BEST: dict[str, Any] = {"simulations": 100, "max_depth": 40, "exploration": "chES",
                              "entropy": "gH", "rollout": "rRS", "rollout_action": "bRA",
                              "belief": "cF"}
#: the best row of the paper's building table (100 simulations)
BUILDING_TABLE_BEST: dict[str, Any] = {"simulations": 100, "max_depth": 14,
                                       "exploration": "ehES", "entropy": "gH",
                                       "rollout": "snRS", "rollout_action": "bRA",
                                       "belief": "cF"}
#: the configuration by scenario name; any other scenario takes the building table's
PAPER_CONFIGURATIONS: dict[str, dict[str, Any]] = {
    "small": TABLE_1_BEST, "large": LARGE_BEST, "cross": LARGE_BEST}


def paper_configuration(scenario_name: str, objective: str = "discounted") -> dict[str, Any]:
    """The POMCP parameters the paper's settings give for the scenario ``scenario_name`` (a
    preset's name; any other name takes the building table's best), under ``objective``:
    its depth only under the paper's own, discounted objective."""
    config = dict(PAPER_CONFIGURATIONS.get(scenario_name, BUILDING_TABLE_BEST))
    if objective != "discounted":
        del config["max_depth"]
    return config
