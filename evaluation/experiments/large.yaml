# The paper's large environment (LE) with 100 simulations per step: chES, thES, rrES, dfES
# (the paper reports success within 40 steps of 50%, 28%, 27% and 18%); the sweep beside them.
name: large
seed: 0
trials: 100
quick_trials: 4
scenarios: [large]
responders: [goal_seeker]
policies:
  - sweep
  - {name: pomcp, simulations: 100, max_depth: 40, exploration: chES}
  - {name: pomcp, simulations: 100, max_depth: 40, exploration: thES}
  - {name: pomcp, simulations: 100, max_depth: 40, exploration: rrES}
  - {name: pomcp, simulations: 100, max_depth: 40, exploration: dfES}
