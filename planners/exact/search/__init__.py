"""The compiled bound search over the drone's exact beliefs: the solver and its numba
kernels, the graph of belief nodes they grow, the grid symmetries that merge beliefs, and the
co-location bound that raises a node's lower bound."""
