# Fleets: steps to the survivor against the number of drones (1, 2, 4), with one and with
# three responders, on building and random64. The drones share every sighting. Beside the
# lone recommended drone (and as many of it flying independently, each planning as if alone),
# the coordinated drones (the candidates split among them each step, each drone flying the
# watch planner on its part), the partitioned sweep and the oracle. The report's fleet table
# gives each fleet's steps over the lone drone's and the coordinated drones' gain over
# independent ones, on the same episodes; its plots draw steps against the number of drones.
name: fleet
seed: 0
trials: 200
quick_trials: 10
scenarios: [building, random64]
responders: [goal_seeker]
n_responders: [1, 3]
drones: [1, 2, 4]
share: all
policies:
  - recommended
  - {name: coordinated, drone: watch}
  - partitioned_sweep
  - oracle
