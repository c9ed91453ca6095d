"""Responder behaviour models: each is both a policy for a responder agent and the generative
model the drone's filters and planner simulate (DESIGN.md section 2). Models arrive with the
issue "Pluggable responder behaviour models"."""
