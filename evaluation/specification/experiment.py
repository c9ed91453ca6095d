"""Experiment files (YAML or TOML): scenarios x true responder models x drone policies x team
sizes x the drone's assumed models x trials, with one master seed.

Everything is validated before any episode runs; an error names the file, the key, the value and
what is allowed. An experiment expands into episode tasks, each keyed by (experiment name,
config hash, trial) and seeded from the master seed, the configuration's world and the trial
alone: results do not depend on the order, the backend or the number of workers, and every
policy meets the same episodes.

Example::

    name: robustness-small
    seed: 0
    trials: 20
    scenarios: [small, {preset: random64, seed: 3}, {map: maps/room.map, targets: 6}]
    responders: [goal_seeker, {model: noisy_rational, beta: 2}, [goal_seeker, lazy]]
    n_responders: [1]            # a team given as a list sets its own size
    policies: [sweep, {name: pomcp, simulations: 1000, exploration: chES}]
    assumed: [true]              # "true": the drone assumes the true model; or model specs
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import ConfigDict, Field, ValidationError
from pydantic.dataclasses import dataclass as pydantic_dataclass

import responders
from airsar_marl import DEFAULT_SENSOR, SHARE_MODES, Scenario, ScenarioWarning, Sensor
from airsar_marl.hazards import Hazards, parse_hazards
from evaluation.specification.scenarios import (
    BenchmarkMapsMissing,
    load_scenario,
    resolve_scenario_entries,
    resolve_scenarios,
)
from evaluation.specification.seeds import episode_seed
from evaluation.specification.training_config import TrainConfig
from planners.drone_policy import EpisodeSetup
from planners.fleet import fleet_entry, fleet_from_entry, is_fleet_entry
from planners.policies.registry import POLICIES, make_policy

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

ModelSpec = str | dict[str, Any]
#: the most drones a fleet of an experiment flies
MAX_DRONES = 8


class ExperimentError(ValueError):
    """An experiment file that cannot run, with every problem found."""

    def __init__(self, source: str, problems: Sequence[str]) -> None:
        super().__init__(source, tuple(problems))
        self.source, self.problems = source, tuple(problems)

    def __str__(self) -> str:
        lines = "\n".join(f"  - {p}" for p in self.problems)
        return f"{self.source}: {len(self.problems)} problem(s):\n{lines}"


_STRICT = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


@pydantic_dataclass(config=_STRICT)
class ExperimentFile:
    """The file's shape (types and ranges); :class:`Experiment` checks the meaning.

    Attributes:
        name: the experiment's key in the results store.
        seed: master seed (every episode's seed derives from it and the episode's key).
        trials: episodes per configuration.
        scenarios: presets (``small``), ``{preset: name, ...options}`` or
            ``{map: path, ...options}`` (paths relative to the experiment file).
        responders: true responder models; a list is a team, one model per responder.
        policies: drone policies: a name, or ``{name: pomcp, ...POMCP parameters}``.
        n_responders: team sizes for single-model entries.
        assumed: the drone's assumed models: ``true`` (the true ones) or model specs.
        max_steps: step limit (default: each scenario's).
        quick_trials: trials for a first look (``airsar reproduce --quick``).
        sensor_range, detection_prob: the drone's sensor.
        sensor: the sensor's other fields (:class:`airsar_marl.sensor.Sensor`: ``kind: los``
            for a camera, ``falloff``, ``falloff_scale``, ``confirm_range``,
            ``confirm_prob``); empty: the default ``hops`` sensor.
        hazards: the hazard layer of every scenario (``default``, ``uniform:0.05``,
            ``clusters:0.05:4``, a ``.json`` prior map, or the fields of
            :class:`airsar_marl.hazards.Hazards`); None: no hazards.
        train: how the experiment trains the learned drones it names as ``{name: learned,
            trained: true}`` (``airsar train``'s settings, the fields of
            :class:`~evaluation.specification.training_config.TrainConfig`; the scenario, team,
            sensor and models come from each configuration: the drone is trained with its
            assumed models as the true ones).
        quick_train: what ``--quick`` changes in ``train`` (e.g. fewer timesteps).
        optimum: whether ``airsar reproduce``'s report grades each configuration against the
            certified optimum (on the worlds small enough to solve).
        drones: fleet sizes: each configuration is flown by fleets of each size (a drone
            policy by independent drones, a fleet policy as it decides).
        share: what a fleet's drones share (``all``: every sighting, one belief; ``none``).
    """

    name: str = Field(min_length=1)
    scenarios: list[str | dict[str, Any]] = Field(min_length=1)
    responders: list[ModelSpec | list[ModelSpec]] = Field(min_length=1)
    policies: list[str | dict[str, Any]] = Field(min_length=1)
    seed: int = 0
    trials: int = Field(default=10, ge=1)
    n_responders: list[int] = Field(default_factory=lambda: [1], min_length=1)
    assumed: list[bool | ModelSpec] = Field(default_factory=lambda: [True], min_length=1)
    max_steps: int | None = Field(default=None, ge=1)
    quick_trials: int | None = Field(default=None, ge=1)
    sensor_range: int = Field(default=DEFAULT_SENSOR.range, ge=0)
    detection_prob: float = Field(default=DEFAULT_SENSOR.detection_prob, gt=0.0, le=1.0)
    sensor: dict[str, Any] = Field(default_factory=dict)
    hazards: str | dict[str, Any] | None = None
    train: dict[str, Any] = Field(default_factory=dict)
    quick_train: dict[str, Any] = Field(default_factory=dict)
    optimum: bool = False
    drones: list[int] = Field(default_factory=lambda: [1], min_length=1)
    share: Literal["all", "none"] = "all"


_SHIPPED_DIR = resources.files("evaluation") / "experiments"
#: the experiments shipped with the package (``airsar reproduce NAME``)
SHIPPED = tuple(sorted(p.name.removesuffix(".yaml") for p in _SHIPPED_DIR.iterdir()
                       if p.name.endswith(".yaml")))


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run: its key, seed and fully resolved configuration; to run a stored
    episode again, also what its seed does not give (``replay``: what the clock decided, as
    the store kept it)."""

    experiment: str
    config_hash: str
    trial: int
    seed: int
    config: dict[str, Any]
    replay: dict[str, Any] | None = None


def config_hash(config: Mapping[str, Any]) -> str:
    """A short, stable hash of a configuration (canonical JSON)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


#: the training settings of a learned drone an experiment trains that come from each
#: configuration (:meth:`Experiment.training_settings`), never from its ``train:`` (the
#: assumed models are the true ones in training, so ``assumed`` is not given at all)
PER_CONFIGURATION = ("scenario", "responders", "n_responders", "assumed", "sensor_range",
                     "detection_prob", "sensor")


def config_sensor(config: Mapping[str, Any]) -> Sensor:
    """The drone's sensor a configuration (or training settings) names."""
    return Sensor.of(range=config.get("sensor_range"),
                     detection_prob=config.get("detection_prob"), **config.get("sensor", {}))


class Experiment:
    """A validated experiment. Build with :meth:`load` (a file), :meth:`shipped` or
    :meth:`from_dict`; each refuses an experiment that cannot run, naming every problem."""

    def __init__(self, spec: ExperimentFile, source: str, base_dir: Path,
                 models_dir: str | os.PathLike | None = None) -> None:
        self.spec = spec
        self.source = source
        self.base_dir = base_dir
        #: where the learned drones the experiment trains are kept, one folder each
        self.models_dir = Path(models_dir or f"{spec.name}-models").resolve()

    def with_models_dir(self, models_dir: str | os.PathLike) -> Experiment:
        """The same experiment, its trained drones kept under ``models_dir``."""
        return Experiment(self.spec, self.source, self.base_dir, models_dir)

    # -- loading -----------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | os.PathLike, overrides: Mapping[str, Any] | None = None
             ) -> Experiment:
        """The experiment file at ``path``; ``overrides`` replace its top-level keys as if the
        file said them (``{"assumed": [{"model": "lazy"}]}``)."""
        path = Path(path)
        source = str(path)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise ExperimentError(source, ["no such experiment file"]) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ExperimentError(source, [f"cannot read the file: {exc}"]) from None
        try:
            if path.suffix.lower() == ".toml":
                data = tomllib.loads(text)
            elif path.suffix.lower() in (".yaml", ".yml"):
                data = yaml.safe_load(text)
            else:
                raise ExperimentError(source, [f"unknown file type {path.suffix!r}: use .yaml, "
                                               ".yml or .toml"])
        except (yaml.YAMLError, tomllib.TOMLDecodeError) as exc:
            raise ExperimentError(source, [f"not valid {path.suffix[1:].upper()}: {exc}"]) \
                from None
        if overrides and isinstance(data, Mapping):
            data = {**data, **overrides}
        return cls.from_dict(data, source=source, base_dir=path.parent)

    @classmethod
    def shipped(cls, name: str, quick: bool = False, sensor: Sensor | None = None
                ) -> Experiment:
        """One of the paper's experiments shipped with the package (``table1``, ``table2``,
        ``large``); ``quick`` runs its ``quick_trials`` instead of all trials; ``sensor``
        replaces the file's (the experiment then takes the sensor's label into its name,
        ``maps-los8-d0.9-c2``, so its results keep apart)."""
        if name not in SHIPPED:
            raise ExperimentError(name, [f"no shipped experiment {name!r}; available: "
                                         f"{', '.join(SHIPPED)}"])
        path = _SHIPPED_DIR / f"{name}.yaml"
        data = yaml.safe_load(path.read_text())
        if quick and data.get("quick_trials"):
            data = {**data, "trials": data["quick_trials"], "name": f"{data['name']}-quick"}
        if quick and data.get("quick_train"):
            data = {**data, "train": {**data.get("train", {}), **data["quick_train"]}}
        if sensor is not None:
            data = {**data, "name": f"{data['name']}-{sensor.label()}",
                    "sensor_range": sensor.range, "detection_prob": sensor.detection_prob,
                    "sensor": sensor.other_fields()}
        return cls.from_dict(data, source=f"{name}.yaml (shipped)", base_dir=".")

    @classmethod
    def from_dict(cls, data: Any, source: str = "<experiment>",
                  base_dir: str | os.PathLike = ".") -> Experiment:
        """Validate ``data`` whole, its shape and its meaning together, and refuse it with
        every problem at once: each scenario is loaded, each responder model compiled on each
        scenario and each policy reset on each, so nothing fails once episodes run."""
        if not isinstance(data, Mapping):
            raise ExperimentError(source, ["the file must hold a mapping of keys (name, "
                                           "scenarios, responders, policies, ...)"])
        problems: list[str] = []
        data = _read_model_files(data, Path(base_dir), problems)
        spec = None
        try:
            spec = ExperimentFile(**data)
        except ValidationError as exc:
            problems += [_describe(e) for e in exc.errors()]
        except TypeError as exc:
            problems.append(str(exc))
        problems += _MeaningCheck(data, Path(base_dir)).problems()
        if problems:
            raise ExperimentError(source, problems)
        return cls(spec, source, Path(base_dir))

    # -- expansion ---------------------------------------------------------------------------
    @cached_property
    def configs(self) -> list[dict[str, Any]]:
        """Every configuration (without the trial), in a fixed order."""
        out = []
        spec = self.spec
        for scenario_spec in resolve_scenarios(spec.scenarios, self.base_dir):
            for entry in spec.responders:
                teams = [list(entry)] if isinstance(entry, list) else \
                    [[entry] * n for n in spec.n_responders]
                for team in teams:
                    true = [responders.from_config(m).config() for m in team]
                    for assumed in spec.assumed:
                        drone_models = list(true) if assumed is True else \
                            [responders.from_config(assumed).config()] * len(team)
                        for policy, n_drones in itertools.product(spec.policies,
                                                                  spec.drones):
                            name, params = _policy_parts(policy)
                            if is_trained_entry(policy):
                                params = {**params, "path": str(self.trained_folder(
                                    scenario_spec, drone_models))}
                            fleet = is_fleet_entry(policy)
                            config = {
                                "scenario": scenario_spec, "responders": true,
                                "assumed": drone_models,
                                "policy": fleet_entry(name, params.get("drone")) if fleet
                                else {"name": name, **params},
                                "max_steps": spec.max_steps,
                                "sensor_range": spec.sensor_range,
                                "detection_prob": spec.detection_prob,
                            }
                            if fleet or n_drones > 1:  # (no keys for a lone drone: the
                                config["drones"] = n_drones  # hashes of before)
                                config["share"] = spec.share
                            if spec.sensor:  # (no key without: the hashes of before)
                                config["sensor"] = dict(spec.sensor)
                            layer = self.hazards_of(scenario_spec)
                            if layer is not None:  # (no key without: the hashes of before)
                                config["hazards"] = layer.config()
                            if config not in out:  # e.g. assumed: [true, <the true model>]
                                out.append(config)
        return out

    def hazards_of(self, scenario_spec: Mapping[str, Any]) -> Hazards | None:
        """The hazard layer of one scenario: the file's, its default read for the scenario
        (a preset's, or the maps')."""
        hazards = self.spec.hazards
        if isinstance(hazards, str) and hazards.lower().endswith(".json"):
            hazards = str(self.base_dir / hazards)
        return parse_hazards(hazards, str(scenario_spec.get("preset", "map")))

    def training_settings(self, scenario_spec: Mapping[str, Any], assumed: Sequence[Any]
                          ) -> dict[str, Any]:
        """The :class:`~evaluation.specification.training_config.TrainConfig` fields of the
        learned drone trained for one world: the experiment's ``train`` settings, and the
        world's scenario, sensor and the drone's assumed models as the true ones in
        training."""
        settings = {**self.spec.train, "scenario": dict(scenario_spec),
                    "responders": list(assumed), "n_responders": len(assumed),
                    "sensor_range": self.spec.sensor_range,
                    "detection_prob": self.spec.detection_prob}
        if self.spec.sensor:  # (no key without: the folders of before)
            settings["sensor"] = dict(self.spec.sensor)
        return settings

    def trained_folder(self, scenario_spec: Mapping[str, Any], assumed: Sequence[Any]) -> Path:
        """The model folder of the learned drone trained for one world: named by a hash of
        its training settings, so a changed setting trains a new drone."""
        return self.models_dir / config_hash(self.training_settings(scenario_spec, assumed))

    def trainings(self) -> list[tuple[Path, dict[str, Any]]]:
        """Each learned drone the experiment trains: its folder and training settings."""
        out: dict[Path, dict[str, Any]] = {}
        for config in self.configs:
            policy = config["policy"]
            if is_trained_entry(policy):
                folder = Path(policy["path"])
                out[folder] = self.training_settings(config["scenario"], config["assumed"])
        return list(out.items())

    def tasks(self) -> list[EpisodeTask]:
        """Every episode of the experiment.

        An episode's seed is :func:`evaluation.running.episode.episode_seed` of the master seed and
        the trial, whatever the configuration: every policy and every world meets the same
        random numbers (common random numbers, so comparisons are paired), and
        ``run_episodes(..., seed=master)`` in Python plays exactly these episodes.
        """
        out = []
        for config in self.configs:
            key = config_hash(config)
            for trial in range(self.spec.trials):
                out.append(EpisodeTask(self.spec.name, key, trial,
                                       episode_seed(self.spec.seed, trial), config))
        return out


def read_model_file(path: str | os.PathLike) -> dict[str, Any]:
    """A responder model config stored as JSON (``airsar fit`` writes them): usable wherever
    a model is named, e.g. ``--assumed fitted.json``."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"model file {os.fspath(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"model file {os.fspath(path)!r}: cannot read it ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"model file {os.fspath(path)!r} is not valid JSON: {exc}") from None
    if not isinstance(data, dict) or "model" not in data:
        raise ValueError(f"model file {os.fspath(path)!r} must hold one model config, e.g. "
                         '{"model": "goal_seeker", "p_still": 0.4}')
    return data


def _is_model_file(entry: object) -> bool:
    return isinstance(entry, str) and entry.lower().endswith(".json")


def _read_model_files(data: Mapping[str, Any], base_dir: Path, problems: list[str]
                      ) -> dict[str, Any]:
    """``responders`` and ``assumed`` with every ``*.json`` entry replaced by the model it
    holds (paths relative to the experiment file); unreadable files become problems."""
    def read(entry: Any, where: str) -> Any:
        if isinstance(entry, list):
            return [read(e, f"{where}[{j}]") for j, e in enumerate(entry)]
        if not _is_model_file(entry):
            return entry
        path = Path(entry) if Path(entry).is_absolute() else base_dir / entry
        try:
            return read_model_file(path)
        except ValueError as exc:
            problems.append(f"{where} = {entry!r}: {exc}")
            return entry

    out = dict(data)
    for key in ("responders", "assumed"):
        if isinstance(data.get(key), list):
            out[key] = [read(e, f"{key}[{i}]") for i, e in enumerate(data[key])]
    return out


class _MeaningCheck:
    """What the schema cannot see, checked on the raw file so that it runs beside the schema
    check: entries of the wrong type are the schema's to report and are passed over here."""

    def __init__(self, data: Mapping[str, Any], base_dir: Path) -> None:
        self.data = data
        self.base_dir = base_dir
        self.found: list[str] = []
        self.fleet_sizes: list[int] = [1]

    def _entries(self, key: str) -> list[tuple[int, Any]]:
        value = self.data.get(key)
        return list(enumerate(value)) if isinstance(value, list) else []

    def problems(self) -> list[str]:
        scenarios = self._scenarios()
        teams = self._models(scenarios)
        self.fleet_sizes = self._fleet_sizes()
        self._policies(scenarios, teams)
        self._hazards(scenarios)
        self._sensor(scenarios)
        return self.found

    def _given_sensor(self) -> Sensor | None:
        """The sensor the file names (None, and said, where its fields are wrong; the
        range's and detection probability's types are the schema's to report)."""
        given = {k: self.data[k] for k in ("sensor_range", "detection_prob")
                 if isinstance(self.data.get(k), int | float)
                 and not isinstance(self.data.get(k), bool)}
        rest = self.data.get("sensor") or {}
        if not isinstance(rest, Mapping):
            return None
        try:
            return config_sensor({**given, "sensor": rest})
        except ValueError as exc:
            if rest:
                self.found.append(f"sensor = {dict(rest)!r}: {exc}")
            return None

    def _sensor(self, scenarios: list[tuple[str, Scenario]]) -> None:
        """The sensor built on every scenario (a camera needs a grid map)."""
        sensor = self._given_sensor()
        for where, scenario in scenarios if sensor is not None else ():
            try:
                sensor.views(scenario.tables)
            except ValueError as exc:
                self.found.append(f"sensor = {sensor.other_fields()!r} on {where}: {exc}")
                return

    def _hazards(self, scenarios: list[tuple[str, Scenario]]) -> None:
        """The hazard layer read, and its prior laid on every scenario."""
        spec = self.data.get("hazards")
        if spec is None or not isinstance(spec, str | Mapping):
            return
        if isinstance(spec, str) and spec.lower().endswith(".json"):
            spec = str(self.base_dir / spec)
        for where, scenario in scenarios:
            try:
                layer = parse_hazards(spec, scenario.name)
                if layer is not None:
                    layer.prior(scenario)
            except ValueError as exc:
                self.found.append(f"hazards = {self.data['hazards']!r} on {where}: {exc}")
                return

    def _scenarios(self) -> list[tuple[str, Scenario]]:
        loaded, missing = [], []
        for i, entry in self._entries("scenarios"):
            if not isinstance(entry, str | Mapping):
                continue
            where = f"scenarios[{i}] = {entry!r}"
            try:
                for spec in resolve_scenario_entries(entry, self.base_dir):
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always", ScenarioWarning)
                        scenario = load_scenario(spec)
                    for warning in caught:
                        warnings.warn(f"{where}: {warning.message}", ScenarioWarning,
                                      stacklevel=4)
                    loaded.append((f"scenarios[{i}]", scenario))
            except BenchmarkMapsMissing as exc:  # left out (and said) if others remain
                missing.append(f"{where}: {_message(exc)}")
            except Exception as exc:  # a map that does not parse, a bad option, ...
                self.found.append(f"{where}: {_message(exc)}")
        if missing and not loaded:
            self.found += missing
        return loaded

    def _compile(self, where: str, spec: Any, scenarios: list[tuple[str, Scenario]]
                 ) -> responders.ResponderModel | None:
        try:
            model = responders.from_config(spec)
        except (ValueError, TypeError) as exc:
            self.found.append(f"{where} = {spec!r}: {exc}")
            return None
        for scenario_key, scenario in scenarios:
            try:
                model.compile(scenario)
            except Exception as exc:
                self.found.append(f"{where} = {spec!r} on {scenario_key}: {_message(exc)}")
                return None
        return model

    def _models(self, scenarios: list[tuple[str, Scenario]]) -> list[list[Any]]:
        """Compile every model on every scenario; returns the teams whose models are sound."""
        teams = []
        sizes = []
        raw = self.data.get("n_responders", [1])
        for i, n in enumerate(raw if isinstance(raw, list) else []):
            if isinstance(n, bool) or not isinstance(n, int):
                continue  # the schema's to report
            if n < 1:
                self.found.append(f"n_responders[{i}] = {n}: must be at least 1")
            else:
                sizes.append(n)
        for i, entry in self._entries("responders"):
            team = entry if isinstance(entry, list) else [entry]
            if not team:
                self.found.append(f"responders[{i}] = []: a team needs at least one model")
                continue
            sound = True
            for j, model in enumerate(team):
                where = f"responders[{i}]" + (f"[{j}]" if isinstance(entry, list) else "")
                if isinstance(model, str | Mapping):
                    sound &= self._compile(where, model, scenarios) is not None
            if sound and isinstance(entry, list):
                teams.append(list(entry))
            elif sound:
                teams += [[entry] * n for n in sizes]
        for i, entry in self._entries("assumed"):
            if entry is False:
                self.found.append(f"assumed[{i}] = false: use true (the true models) or a "
                                  "model")
            elif entry is not True and isinstance(entry, str | Mapping):
                self._compile(f"assumed[{i}]", entry, scenarios)
        return teams

    def _policies(self, scenarios: list[tuple[str, Scenario]], teams: list[list[Any]]
                  ) -> None:
        """Build every policy, and reset it on every scenario for every team size (its belief
        and planner parameters are checked there)."""
        sizes = {len(team): team for team in teams}
        for i, entry in self._entries("policies"):
            if not isinstance(entry, str | Mapping):
                continue
            name, params = _policy_parts(entry)
            where = f"policies[{i}] = {entry!r}"
            if is_fleet_entry(entry):
                self._fleet(where, entry, scenarios, sizes)
                continue
            if is_trained_entry(entry):  # trained before the episodes run
                self._trained(where, params)
                continue
            try:
                policy = make_policy(name, **params)
            except (ValueError, TypeError) as exc:
                self.found.append(f"{where}: {exc}")
                continue
            if self._resets(where, policy, scenarios, sizes, n_drones=1) and \
                    max(self.fleet_sizes) > 1:  # flown by independent drones too
                self._fleet(where, entry, scenarios, sizes)

    def _fleet_sizes(self) -> list[int]:
        """The fleet sizes the file names (those of the wrong type are the schema's)."""
        raw = self.data.get("drones", [1])
        sizes = [n for n in (raw if isinstance(raw, list) else [])
                 if isinstance(n, int) and not isinstance(n, bool)]
        for i, n in enumerate(sizes):
            if not 1 <= n <= MAX_DRONES:
                self.found.append(f"drones[{i}] = {n}: a fleet has 1 to {MAX_DRONES} drones")
        return [n for n in sizes if 1 <= n <= MAX_DRONES] or [1]

    def _fleet(self, where: str, entry: Any, scenarios: list[tuple[str, Scenario]],
               teams: Mapping[int, list[Any]]) -> None:
        """A fleet policy, reset on every scenario for the largest fleet and every team."""
        try:
            fleet = fleet_from_entry(entry)
        except (ValueError, TypeError) as exc:
            self.found.append(f"{where}: {exc}")
            return
        self._resets(where, fleet, scenarios, teams, n_drones=max(self.fleet_sizes))

    def _resets(self, where: str, policy: Any, scenarios: list[tuple[str, Scenario]],
                teams: Mapping[int, list[Any]], n_drones: int) -> bool:
        """Whether ``policy`` (a drone's or a fleet's) resets on every scenario with every
        team in a fleet of ``n_drones``; the first failure is a problem."""
        sensor = self._given_sensor() or Sensor()  # (a bad one is named where it is checked)
        share = self.data.get("share", "all")
        for scenario_key, scenario in scenarios:
            for team in teams.values():
                setup = EpisodeSetup(scenario, tuple(team), sensor, seed=0,
                                     true_target=scenario.targets[0], n_drones=n_drones,
                                     share=share if share in SHARE_MODES else "all")
                try:
                    policy.reset(setup)
                except Exception as exc:
                    self.found.append(f"{where} on {scenario_key} with {len(team)} "
                                      f"responder(s): {_message(exc)}")
                    return False
        return True

    def _trained(self, where: str, params: Mapping[str, Any]) -> None:
        """A learned drone the experiment trains: its entry and the ``train`` settings."""
        if params.get("trained") is not True:
            self.found.append(f"{where}: trained must be true (or give a path instead)")
        other = sorted(set(params) - {"trained", "deterministic"})
        if other:
            self.found.append(f"{where}: {', '.join(other)} cannot go with trained: true "
                              "(training settings go under train:)")
        settings = {**self.data.get("train", {}), **self.data.get("quick_train", {})} \
            if isinstance(self.data.get("train", {}), Mapping) and \
            isinstance(self.data.get("quick_train", {}), Mapping) else {}
        fixed = sorted(set(settings) & set(PER_CONFIGURATION))
        if fixed:
            self.found.append(f"train: {', '.join(fixed)} come from each configuration, not "
                              "from train:")
            return
        try:
            TrainConfig(**settings)
        except (ValueError, TypeError) as exc:
            self.found.append(f"train = {settings!r}: {exc}")


def is_trained_entry(entry: Any) -> bool:
    """Whether a policy entry names a drone the experiment trains: a policy whose
    configuration is trainable, its entry marked ``trained``."""
    if not isinstance(entry, Mapping) or "trained" not in entry or \
            not isinstance(entry.get("name"), str):
        return False
    try:
        return POLICIES.get_class(entry["name"]).Config.trainable
    except ValueError:  # an unknown policy: said where the entry is checked
        return False


def _message(exc: BaseException) -> str:
    """An exception as a one-line problem; its type is named unless it is a plain
    ValueError (whose message says what is wrong)."""
    if isinstance(exc, ValueError) and type(exc).__name__ in ("ValueError", "MapError"):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _policy_parts(entry: str | Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    if isinstance(entry, str):
        return entry, {}
    params = dict(entry)
    return str(params.pop("name", "")), params


def _describe(error: Mapping[str, Any]) -> str:
    """One pydantic error as 'key = value: what is allowed'."""
    loc = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error["loc"]).lstrip(".")
    if error["type"] == "missing":
        return f"{loc}: required key is missing"
    if error["type"] == "unexpected_keyword_argument":
        return f"{loc}: unknown key (allowed: {', '.join(ExperimentFile.__dataclass_fields__)})"
    value = error.get("input")
    return f"{loc or '<file>'} = {value!r}: {error['msg']}"
