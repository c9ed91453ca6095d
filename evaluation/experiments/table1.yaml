# The paper's Table 1: the small environment (SE), the paper's responder, 1000 and 100
# simulations per step, max depth 14, four exploration strategies, 100 trials; the corner sweep
# beside them, and the oracle, so the report can say how much of the sweep-to-oracle gap each
# strategy closes. The paper does not say whether moves are 4- or 8-connected: both are run.
name: table1
seed: 0
trials: 100
quick_trials: 20
scenarios:
  - {preset: small, connectivity: 4}
  - {preset: small, connectivity: 8}
responders: [goal_seeker]
policies:
  - sweep
  - oracle
  - {name: pomcp, simulations: 1000, max_depth: 14, exploration: chES}
  - {name: pomcp, simulations: 1000, max_depth: 14, exploration: rrES}
  - {name: pomcp, simulations: 1000, max_depth: 14, exploration: thES}
  - {name: pomcp, simulations: 1000, max_depth: 14, exploration: dfES}
  - {name: pomcp, simulations: 100, max_depth: 14, exploration: chES}
  - {name: pomcp, simulations: 100, max_depth: 14, exploration: rrES}
  - {name: pomcp, simulations: 100, max_depth: 14, exploration: thES}
  - {name: pomcp, simulations: 100, max_depth: 14, exploration: dfES}
