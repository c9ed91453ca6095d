"""The repository's layout is the architecture, and what it installs works on its own: a wheel
built from the checkout, installed into a fresh virtual environment, imports and runs from
outside the checkout."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

from shared_data import REPO

PACKAGES = ("airsar_marl", "responders", "planners", "evaluation")


def test_the_packages_sit_at_the_top_of_the_repository():
    for name in (*PACKAGES, "tests"):
        assert (REPO / name).is_dir(), name
    assert (REPO / "pyproject.toml").is_file()
    assert not (REPO / "src").exists()


@pytest.fixture(scope="module")
def fresh_install(tmp_path_factory) -> Path:
    """A new virtual environment holding only the wheel built from this checkout; the
    dependencies are borrowed from the running environment through a .pth file (which adds
    their folders, not their .pth files, so the checkout's editable install stays out)."""
    root = tmp_path_factory.mktemp("fresh")
    source = root / "source"  # a copy: setuptools writes build/ beside the sources
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".*_cache"))
    wheels = root / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(source)], check=True, cwd=root)
    (wheel,) = wheels.glob("airsar_marl-*.whl")
    env_dir = root / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], check=True, capture_output=True, text=True,
                          cwd=root).stdout.strip()
    borrowed = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site) / "borrowed_dependencies.pth").write_text("\n".join(sorted(borrowed)) + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
                   check=True, cwd=root)
    return env_dir


@pytest.mark.slow
def test_a_wheel_installed_in_a_fresh_venv_imports_from_outside_the_checkout(fresh_install,
                                                                           tmp_path):
    python = fresh_install / "bin" / "python"
    code = ("import json, " + ", ".join(PACKAGES) + "; from importlib import resources; "
            "from evaluation.specification.experiment import Experiment; "
            "page = resources.files('evaluation.people') / 'static'; "
            "print(json.dumps({'files': [m.__file__ for m in (" + ", ".join(PACKAGES) + ")], "
            "'shipped': len(Experiment.shipped('table1').tasks()), "
            "'page': sorted(p.name for p in page.iterdir())}))")
    found = json.loads(subprocess.run([str(python), "-c", code], check=True, cwd=tmp_path,
                                      capture_output=True, text=True).stdout)
    for file in found["files"]:
        assert Path(file).is_relative_to(fresh_install), file
        assert not Path(file).is_relative_to(REPO), file
    assert found["shipped"] > 0  # the experiment files are package data
    assert found["page"] == ["index.html", "play.css", "play.js"]  # and the play page


@pytest.mark.slow
def test_the_installed_command_runs_a_real_evaluation(fresh_install, tmp_path):
    airsar = fresh_install / "bin" / "airsar"
    result = subprocess.run([str(airsar), "run", "--policy", "sweep", "--episodes", "4",
                             "--json"], check=True, cwd=tmp_path, capture_output=True,
                            text=True)
    summary = json.loads(result.stdout)
    assert summary["episodes"] == 4 and summary["success_rate"] == 1.0
