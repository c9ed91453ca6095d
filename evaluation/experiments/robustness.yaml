# Robustness: every responder model as the true one, against a drone that assumes each of them
# (the matrix true model x assumed model), on the small environment; the greedy baseline (its
# belief uses the assumed model) and POMCP with 300 simulations.
name: robustness
seed: 0
trials: 20
quick_trials: 5
scenarios: [small]
responders: [goal_seeker, noisy_rational, random_walk, misinformed, sweeper, lazy, hesitant]
assumed: [goal_seeker, noisy_rational, random_walk, misinformed, sweeper, lazy, hesitant]
policies:
  - greedy
  - {name: pomcp, simulations: 300, max_depth: 14}
