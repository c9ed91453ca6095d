"""The drone's beliefs, goal recognition, POMCP and baselines (DESIGN.md section 3). They arrive
with the beliefs and planner issues."""
