"""How fitted parameters are reported: with their standard errors, or in words where the
trajectories do not pin them down."""

from __future__ import annotations

import math

from evaluation.people.fitting import _estimate


def test_a_parameter_the_likelihood_does_not_pin_down_is_said_in_words():
    assert _estimate("p_still", 0.3, 0.017) == "p_still=0.300±0.017"
    for error in (math.inf, math.nan):
        said = _estimate("epsilon", 0.05, error)
        assert said == "epsilon=0.050 (not identified by these trajectories)"
        assert "inf" not in said and "nan" not in said
