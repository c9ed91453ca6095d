"""Without the ``learn`` extra everything else imports and runs, and the learned drone says
what to install."""

from __future__ import annotations

import subprocess
import sys

BLOCKED = """
import sys

class Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3", "sb3_contrib"):
            raise ImportError(f"{name} is not installed")

sys.meta_path.insert(0, Blocked())
"""


def test_the_learned_drone_without_the_extra_names_what_to_install():
    code = BLOCKED + """
from airsar_marl import make_scenario
from evaluation.running.episode import run_episodes
from evaluation.specification.experiment import Experiment
from planners import make_policy
from planners.learned import LearnedDrone

assert len(Experiment.shipped("learned", quick=True).tasks()) > 0
run_episodes(make_scenario("small"), make_policy("sweep"), ["goal_seeker"], 1)
try:
    LearnedDrone().reset(make_scenario("small"))
except ImportError as exc:
    print(exc)
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert "pip install 'airsar-marl[learn]'" in result.stdout


def test_reproduce_learned_without_the_extra_says_what_to_install_before_any_training(
        tmp_path):
    code = BLOCKED + """
from evaluation.cli import main
main(["reproduce", "learned", "--quick", "--out", "learned.sqlite"])
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    assert "pip install 'airsar-marl[learn]'" in result.stderr
    assert "training" not in result.stderr.split("needs")[0]
    assert not (tmp_path / "learned-models").exists()
