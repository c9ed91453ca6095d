"""Where every episode's seed comes from: the master seed and the trial alone."""

from __future__ import annotations

import numpy as np


def episode_seed(master_seed: int, episode: int) -> int:
    """Episode ``episode``'s seed under master seed ``master_seed``: the one derivation of
    ``airsar run``, sweeps and :func:`run_episodes` (from these two numbers only, so results
    do not depend on the order or place episodes run in, nor on the policy)."""
    seq = np.random.SeedSequence(master_seed, spawn_key=(episode,))
    return int(seq.generate_state(1, np.uint32)[0])
