"""A responder model and a drone policy of a user's own, in a package built on the fly: found
through its entry points and by ``package.module:Class`` references, by every command."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import responders
from airsar_marl import make_scenario
from airsar_marl.plugins import PluginError
from evaluation.running.episode import run_episode
from planners import POLICIES, make_policy

MODELS = '''
from dataclasses import dataclass
from typing import ClassVar

from responders.base import SingleModeModel, goal_seeking_python


@dataclass(frozen=True)
class Plodder(SingleModeModel):
    """Heads for its target along shortest paths, staying put with p_still."""

    name: ClassVar[str] = "plodder"
    p_still: float = 0.3

    def moves(self, scenario, node, target):
        return goal_seeking_python(scenario, node, target, self.p_still, 1.0, 0.0)


@dataclass(frozen=True)
class Unfinished(SingleModeModel):
    name: ClassVar[str] = "unfinished"
'''

DRONES = '''
import numpy as np

from planners import DronePolicy


class MostLikely(DronePolicy):
    """Heads for the most probable candidate, or for the target once in view."""

    name = "most_likely"

    def __init__(self, patience: int = 0):
        super().__init__()
        self.patience = patience

    def _choose(self, obs):
        if obs.target >= 0:
            return self.step_toward(obs.drone, obs.target)
        if self.step < self.patience:
            return 0
        tb = self.setup.scenario.tables
        k = int(np.argmax(self.belief.target_weights()))
        return self.step_toward(obs.drone, int(tb.target_index[k]))
'''

ENTRY_POINTS = '''
[airsar.responders]
plodder = crowdlab.models:Plodder

[airsar.policies]
most_likely = crowdlab.drones:MostLikely
'''


@pytest.fixture(autouse=True)
def _registries_restored():
    """What a test registers is forgotten after it (other tests list the built-in ones)."""
    with responders.MODELS.scoped(), POLICIES.scoped():
        yield


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory) -> Path:
    """A package ``crowdlab`` with an installed distribution's metadata, on ``sys.path``."""
    root = tmp_path_factory.mktemp("site")
    package = root / "crowdlab"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "models.py").write_text(textwrap.dedent(MODELS))
    (package / "drones.py").write_text(textwrap.dedent(DRONES))
    dist = root / "crowdlab-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: crowdlab\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(ENTRY_POINTS)
    sys.path.insert(0, str(root))
    yield root
    sys.path.remove(str(root))


def _cli(root: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get(
        "PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "evaluation.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_a_sweep_runs_the_plugins_by_entry_point_and_by_reference(plugin_path, tmp_path):
    (tmp_path / "exp.yaml").write_text(textwrap.dedent("""
        name: plugins
        seed: 3
        trials: 4
        scenarios: [small]
        responders: [plodder, {model: "crowdlab.models:Plodder", p_still: 0.6}]
        policies: [most_likely, {name: "crowdlab.drones:MostLikely", patience: 2}, sweep]
    """))
    done = _cli(plugin_path, "sweep", "exp.yaml", "--out", "store.sqlite", "--workers", "2",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    with sqlite3.connect(tmp_path / "store.sqlite") as db:
        rows = db.execute("SELECT config, status FROM episodes").fetchall()
    assert len(rows) == 2 * 3 * 4 and {status for _, status in rows} == {"ok"}
    configs = [json.loads(c) for c, _ in rows]
    # the reference names the class its entry point registered: configs use that name
    assert {(c["responders"][0]["model"], c["responders"][0]["p_still"]) for c in configs} \
        == {("plodder", 0.3), ("plodder", 0.6)}
    assert {c["policy"]["name"] for c in configs} == {"most_likely",
                                                      "crowdlab.drones:MostLikely", "sweep"}
    run = _cli(plugin_path, "run", "--responder", "plodder", "--assumed",
               "crowdlab.models:Plodder", "--policy", "most_likely", "--episodes", "3",
               "--json", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["policy"] == "most_likely"


def test_a_model_defined_in_python_compiles_to_the_tables_of_its_definition(plugin_path):
    sc = make_scenario("small")
    plodder = responders.from_config({"model": "crowdlab.models:Plodder", "p_still": 0.3})
    compiled = plodder.compile(sc)
    tb = sc.tables
    for k, target in enumerate(sc.targets):
        for i, node in enumerate(tb.nodes):
            expected = {(tb.index[n], 0): p for n, p in plodder.moves(sc, node, target).items()
                        if p > 0}
            got = compiled.successors(k, 0, i)
            assert got.keys() == expected.keys()
            assert np.allclose([got[key] for key in expected], list(expected.values()))
    # the same behaviour as the built-in goal seeker with p_direct 1: the same episodes
    mine = run_episode(sc, make_policy("greedy"), [plodder], seed=4)
    builtin = run_episode(sc, make_policy("greedy"), [responders.make(
        "goal_seeker", p_still=0.3, p_direct=1.0)], seed=4)
    assert mine.trajectory == builtin.trajectory


def test_plugins_that_cannot_work_say_why(plugin_path, tmp_path):
    with pytest.raises(PluginError, match=r"responder model 'crowdlab.models:Unfinished'.*"
                                          r"does not implement moves"):
        responders.make("crowdlab.models:Unfinished")
    with pytest.raises(PluginError, match=r"module .crowdlab\.models. has no .Nobody."):
        responders.make("crowdlab.models:Nobody")
    with pytest.raises(PluginError, match=r"cannot import module .crowdlab\.absent."):
        make_policy("crowdlab.absent:Drone")
    with pytest.raises(PluginError, match=r"is not a subclass of planners\.drone_policy"):
        make_policy("crowdlab.models:Plodder")
    plodder = type(responders.make("crowdlab.models:Plodder"))
    with pytest.raises(PluginError, match=r"Plodder.name is '.*'; register it under that name"):
        responders.register("goal_seeker", plodder)
    with pytest.raises(PluginError, match="the name is taken by a built-in class"):
        responders.register("goal_seeker", _nameless_model())
    with pytest.raises(ValueError, match="has no parameter 'speed'; its parameters: patience"):
        make_policy("most_likely", speed=2)
    assert "most_likely" in POLICIES
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nseed: 0\ntrials: 1\nscenarios: [small]\n"
                   "responders: ['crowdlab.models:Nobody']\npolicies: [most_likely]\n")
    done = _cli(plugin_path, "sweep", str(bad), "--out", str(tmp_path / "s.sqlite"),
                cwd=tmp_path)
    assert done.returncode != 0
    assert "responders[0] = 'crowdlab.models:Nobody': responder model " \
        "'crowdlab.models:Nobody': module 'crowdlab.models' has no 'Nobody'" in done.stderr


def _nameless_model() -> type:
    from dataclasses import dataclass

    from responders.base import SingleModeModel

    @dataclass(frozen=True)
    class Nameless(SingleModeModel):
        def moves(self, scenario, node, target):
            return {node: 1.0}

    return Nameless


def test_a_transition_that_leaves_the_graph_is_refused_with_the_state(plugin_path):
    from dataclasses import dataclass
    from typing import ClassVar

    from responders.base import SingleModeModel

    @dataclass(frozen=True)
    class Jumper(SingleModeModel):
        name: ClassVar[str] = "jumper"

        def moves(self, scenario, node, target):
            return {target: 1.0}

    responders.register("jumper", Jumper)
    with pytest.raises(ValueError, match=r"jumper.transition\(node=\(0, 2\), target=\(0, 0\)"
                                         r", mode=0\): \(0, 0\) is not the node or one of its "
                                         "neighbours"):
        responders.make("jumper").compile(make_scenario("small"))


def test_a_broken_entry_point_is_named_when_asked_for(tmp_path):
    dist = tmp_path / "brokenlab-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: brokenlab\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[airsar.responders]\nghost = brokenlab.gone:Ghost\n")
    sys.path.insert(0, str(tmp_path))
    try:
        with pytest.raises(PluginError, match=r"responder model 'ghost' \(entry point 'ghost' = "
                                              r"'brokenlab.gone:Ghost' of group "
                                              r"'airsar.responders' in brokenlab\): cannot be "
                                              "loaded"):
            responders.make("ghost")
        with pytest.raises(PluginError, match="unknown responder model 'goal_seekr'"):
            responders.make("goal_seekr")  # another name: the broken one is passed over
    finally:
        sys.path.remove(str(tmp_path))


def test_a_scoped_registry_forgets_what_was_registered_inside_it():
    from planners.policies.baselines import Sweep

    class Twin(Sweep):
        name = ""

    before = dict(POLICIES)
    with POLICIES.scoped():
        POLICIES.register("twin", Twin)
        assert POLICIES.get_class("twin") is Twin
        POLICIES.get_class("planners.policies.baselines:GreedyNearest")  # by reference too
    assert dict(POLICIES) == before and "twin" not in POLICIES
    with pytest.raises(RuntimeError), POLICIES.scoped():  # restored when the block fails too
        POLICIES.register("twin", Twin)
        raise RuntimeError
    assert "twin" not in POLICIES
