# Robustness: what a drone loses when people are not who it assumes. Every responder model is
# the true one in turn, against a drone (the recommended one) that assumes each model, or the
# uniform mixture of all seven (a drone that hedges: its filter tracks the responder's type);
# on building and random64, where the responder's path says most. The report gives each
# assumed model's loss against the matched drone and its worst case over the true models.
name: robustness
seed: 0
trials: 100
quick_trials: 5
scenarios: [building, random64]
responders: [goal_seeker, noisy_rational, random_walk, misinformed, sweeper, lazy, hesitant]
assumed:
  - goal_seeker
  - noisy_rational
  - random_walk
  - misinformed
  - sweeper
  - lazy
  - hesitant
  - {mixture: [goal_seeker, noisy_rational, random_walk, misinformed, sweeper, lazy, hesitant]}
policies: [recommended]
