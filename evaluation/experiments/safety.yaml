# The safety task: hazards the responders cannot see (each scenario's default layer), and
# drones that keep the responders out of them while they look for the survivor. Beside the
# survivor-only drone (recommended), the scout at several harm costs (its front over the
# mission's lambda), the same scout blind to where the responders are heading (its route
# prediction uniform over the candidates), the escort (flies the responder's most likely route
# ahead of it) and the sweep. The report's safety table gives harm per episode, the share of
# episodes with harm, and harm and steps over the survivor-only drone's on the same episodes.
name: safety
seed: 0
trials: 200
quick_trials: 8
hazards: default
scenarios:
  - building
  - random64
  - {benchmark: "room/room-32-32-4.map"}
  - {benchmark: "maze/maze-32-32-4.map"}
responders: [goal_seeker]
policies:
  - recommended
  - scout
  - {name: scout, harm_cost: 10}
  - {name: scout, harm_cost: 100}
  - {name: scout, harm_cost: 200}
  - {name: scout, intention: uniform}
  - escort
  - sweep
