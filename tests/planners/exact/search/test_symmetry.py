"""The scenario symmetries the bound search merges beliefs under: found where the scenario
has them and refused where anything breaks them, and a search that merges mirror images
finding the same optimum, with fewer nodes, and the same optimal moves."""

from __future__ import annotations

import numpy as np
import pytest

from airsar_marl import Scenario, Sensor, make_scenario
from planners.beliefs.registry import make_belief
from planners.exact.search import graph_kernels as gk
from planners.exact.search.compiled_solver import CompiledSolver, canonical
from planners.exact.search.symmetry import scenario_symmetries
from planners.exact.solver import BeliefSolver
from solver_cases import grid4, move_value

STAY, N, E, S, W = range(5)


def symmetries(scenario, models=("goal_seeker",), **sensor):
    return scenario_symmetries(make_belief("cF", scenario, list(models), **sensor))


def test_the_symmetries_found_are_the_scenarios():
    small = symmetries(make_scenario("small"))  # the mirror about the diagonal
    assert len(small) == 2 and small.moves[1].tolist() == [STAY, W, S, E, N]
    tb = make_scenario("small").tables
    assert all(small.nodes[1][tb.index[(r, c)]] == tb.index[(c, r)] for r, c in tb.nodes)
    building = symmetries(make_scenario("building"))  # north and south exchanged
    assert len(building) == 2 and building.moves[1].tolist() == [STAY, S, E, N, W]
    large = symmetries(make_scenario("large"))  # the square's eight
    assert len(large) == 8 and len({tuple(m) for m in large.moves.tolist()}) == 8
    for found in (small, building, large):  # the identity first; each a permutation
        assert found.nodes[0].tolist() == list(range(found.nodes.shape[1]))
        assert all(sorted(row) == list(range(len(row))) for row in found.nodes.tolist())
        assert all(sorted(row) == list(range(len(row))) for row in found.targets.tolist())


def test_anything_that_breaks_a_symmetry_leaves_the_identity_alone():
    small = make_scenario("small")
    # one responder start: the diagonal mirror moves it, the mirror through its column not
    one_start = Scenario(small.graph, (2, 2), ((1, 2),), small.targets, 16, name="one")
    kept = symmetries(one_start)
    assert len(kept) == 2 and kept.moves[1].tolist() == [STAY, N, W, S, E]
    off_centre = Scenario(small.graph, (2, 1), small.responder_starts, small.targets, 16,
                          name="off")
    assert len(symmetries(off_centre)) == 1
    corners = (small.targets[0], small.targets[1], small.targets[3])  # (4, 0)'s missing
    three = Scenario(small.graph, (2, 2), small.responder_starts, corners, 16, name="three")
    assert len(symmetries(three)) == 1
    assert len(symmetries(small, ["sweeper"])) == 1  # its modes name its start and tour
    assert len(symmetries(small, ["goal_seeker", "random_walk"])) == 2
    assert len(symmetries(small, sensor=Sensor(range=1, detection_prob=0.8))) == 2


def test_a_belief_mapped_by_a_mirror_twice_is_itself_and_the_start_its_own_image():
    sc = make_scenario("small")
    solver = CompiledSolver(sc, ["goal_seeker"])
    problem = solver.problem
    beliefs = [solver.root, *(after for _, _, after in solver.root.outcomes(N))]
    for belief in beliefs:
        w, off, codes, probs = canonical(belief)
        once = (np.empty_like(w), np.empty_like(off), np.empty_like(codes),
                np.empty_like(probs))
        twice = (np.empty_like(w), np.empty_like(off), np.empty_like(codes),
                 np.empty_like(probs))
        gk.mirror_belief(problem, 1, w, off, codes, probs, *once)
        gk.mirror_belief(problem, 1, *once, *twice)
        for before, after in zip((w, off, codes, probs), twice, strict=True):
            assert np.array_equal(before, after)
    w, off, codes, probs = canonical(solver.root)
    image = (np.empty_like(w), np.empty_like(off), np.empty_like(codes), np.empty_like(probs))
    gk.mirror_belief(problem, 1, w, off, codes, probs, *image)
    assert np.array_equal(image[2], codes) and np.allclose(image[3], probs, atol=0)


@pytest.mark.parametrize(("scenario", "models", "sensor"), [
    (make_scenario("small"), [{"model": "goal_seeker", "p_still": 0.0}], {}),
    (grid4(limit=7), ["goal_seeker"], {}),
    (grid4(limit=6), ["goal_seeker", "random_walk"], {}),
    (grid4(limit=6), ["goal_seeker"], {"sensor": Sensor(range=1, detection_prob=0.7)}),
])
def test_merging_mirror_images_keeps_the_optimum_with_fewer_nodes(scenario, models, sensor):
    # (trials to a solved node, without the co-location bound: searches large enough to tell)
    full = {"colocation": False, "trial_share": 0.0, **sensor}
    merged = CompiledSolver(scenario, models, **full)
    plain = CompiledSolver(scenario, models, symmetric=False, **full)
    assert len(merged.symmetries) == 2 and len(plain.symmetries) == 1
    a, b = merged.solve(), plain.solve()
    assert a.exact and b.exact and a.value == pytest.approx(b.value, abs=1e-9)
    assert merged.nodes < 0.75 * plain.nodes


def test_the_best_move_from_a_belief_whose_image_is_stored_is_optimal():
    """Every belief two moves in (half of them stored as their mirror image): the move the
    solver gives is worth the optimum, by the reference solver."""
    scenario = grid4(limit=6)
    reference = BeliefSolver(scenario, ["goal_seeker"])
    solver = CompiledSolver(scenario, ["goal_seeker"])
    mapped = 0
    beliefs = [(after, 1) for move in range(5) for obs, _, after in solver.root.outcomes(move)
               if obs.target < 0]
    for belief, t in beliefs:
        mapped += solver.symmetry_of(belief, t) != 0
        best = reference.exact(belief, t).upper
        action = solver.best_action(belief, t)
        assert move_value(reference, belief, t, action) == pytest.approx(best, abs=1e-9)
    assert 0 < mapped < len(beliefs)
