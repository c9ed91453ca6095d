# random64 (64x64, 6 rooms and corridors, 200 steps) with the paper's responder: POMCP as the
# paper configures it, POMCP planning for the deadline with belief-valued leaves, the belief
# lookahead, and the sweep and the oracle that bound them; the report shows each one's
# information use.
name: random64
seed: 0
trials: 100
quick_trials: 6
scenarios: [random64]
responders: [goal_seeker]
policies:
  - sweep
  - oracle
  - {name: lookahead, depth: 1}
  - {name: pomcp, simulations: 1000, max_depth: 40, rollout: stRS}
  - {name: pomcp, simulations: 1000, time_budget_ms: 8, objective: deadline, max_depth: null,
     ucb_c: 0.1, leaf: tour}
