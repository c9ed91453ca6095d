"""Cheap exact values of a belief, shared by the planners and the solvers: the candidate tour
(a policy's value, so an upper bound on the optimum) and the expectimax a few moves deep
over it."""
