# The learned drone's robustness on building, where success is what the models differ in: a
# drone trained for each true model (goal_seeker, lazy, noisy_rational), for the paper's goal
# seeker alone and for the mixture of the three, each played under every true model beside
# the lookahead one move deep (the planner the drones copy) that assumes the same model, on
# the same episodes. The report's worst-case table compares the mixture-trained drone's worst
# success loss (against the drone trained for the true model) with the mixture-assuming
# planner's. Training follows the shipped building drone's recipe (a copy of the lookahead
# one move deep, then PPO at step size 1e-4), shorter: PPO added nothing beyond noise after
# 30,000 steps there. The recipe names its planner rather than recommended, whose choice on
# building may change as better drones are measured.
name: learned-building
seed: 778
trials: 150
quick_trials: 30
scenarios: [building]
responders: [goal_seeker, lazy, noisy_rational]
assumed: [true, goal_seeker, "goal_seeker|lazy|noisy_rational"]
policies:
  - {name: learned, trained: true}
  - {name: lookahead, depth: 1}
train: {timesteps: 30000, imitate: {name: lookahead, depth: 1}, imitation_episodes: 300,
        learning_rate: 0.0001,
        eval_every: 15000, eval_episodes: 60, optimum_budget_s: 0}
quick_train: {timesteps: 4096, imitation_episodes: 100, eval_every: 4096, eval_episodes: 20}
