"""Training learned drones: the training run and its folder, and the warm start by
imitation of a planner."""
