# Planning on real maps: every MovingAI benchmark map in $AIRSAR_MAPS (or ../shared/maps beside
# the checkout; the maps are third-party data, not part of the package), each with its default
# 4 candidates and step limit, the paper's responder. Beside the default drone (the watch planner on
# these maps): the sweep (reads
# nothing from the responder), the oracle (told the target) and the informed control (told the
# responder's cell every step), so the report gives each drone's information use (the share of
# the sweep-to-oracle gap it closes) and its watching use (of the sweep-to-informed gap).
name: maps
seed: 0
trials: 100
quick_trials: 5
scenarios:
  - {benchmark: "**/*.map"}
responders: [goal_seeker]
policies: [sweep, oracle, informed, recommended]
