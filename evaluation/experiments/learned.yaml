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
# the shipped small drone's recipe (about 5 minutes a drone on 2 cores): a copy of the
# lookahead one move deep (recommended's choice on small), then PPO
train: {timesteps: 100000, imitate: {name: lookahead, depth: 1}, imitation_episodes: 200,
        eval_every: 25000}
quick_train: {timesteps: 8192, imitation_episodes: 100, eval_every: 8192, eval_episodes: 40,
              optimum_budget_s: 0}
optimum: true
