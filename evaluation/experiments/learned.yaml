# A learned drone graded beside the planners on small. The experiment trains a drone
# (airsar train's recipe: MaskablePPO on the features of the drone's belief) for each model the
# drone may assume: each true model, the paper's goal seeker, and the mixture of the three,
# whose filter tracks the responder's type. Each plays beside recommended, POMCP, the sweep and
# the oracle on the same episodes under every true model, so the report gives the robustness
# matrix (what a drone trained for one model loses when people are another, against the drone
# trained for the true one, beside the same loss for the planners) and every drone's steps
# above the certified optimum. The trained drones are kept beside the store (NAME-models), so a
# stopped run trains only what it lacks.
name: learned
seed: 0
trials: 300
quick_trials: 40
scenarios: [small]
responders: [goal_seeker, lazy, noisy_rational]
assumed: [true, goal_seeker, "goal_seeker|lazy|noisy_rational"]
policies:
  - {name: learned, trained: true}
  - recommended
  - {name: pomcp, objective: deadline, leaf: tour, ucb_c: 0.1, max_depth: null, simulations: 300}
  - sweep
  - oracle
train: {timesteps: 60000}
quick_train: {timesteps: 20000, eval_every: 10000, eval_episodes: 40, optimum_budget_s: 0}
optimum: true
