"""A person's episode without the web: the row from the first step, what the page is shown,
the replay of played episodes, the message protocol (property tests) and fitting people."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import example, given, settings
from hypothesis import strategies as st

import responders
from airsar_marl import make_scenario
from evaluation.cli import main
from evaluation.people.fitting import fit_table, human_trajectories
from evaluation.people.protocol import ID_PATTERN, Move, Quit, Refused, Start, parse_message
from evaluation.people.session import PlayedEpisode, PlaySettings
from evaluation.results.store import ResultsStore
from evaluation.running.episode import HUMAN, recorded_actions, run_episode
from evaluation.running.replay import find_task, replay_frames
from evaluation.running.tasks import play_task
from evaluation.specification.experiment import Experiment, ExperimentError
from evaluation.specification.scenarios import load_scenario
from evaluation.specification.seeds import episode_seed
from planners import make_policy


def _played(tmp_path, settings: PlaySettings, participant="P01", store=None):
    store = store or ResultsStore(tmp_path / "p.sqlite")
    return PlayedEpisode(settings, settings.base_config(), participant, store), store


def _play_out(episode: PlayedEpisode, choose) -> None:
    while not episode.done:
        view = episode.view()
        episode.move(Move(view["step"], action=choose(view)))


def test_the_row_is_stored_from_the_start_and_after_every_step(tmp_path):
    settings = PlaySettings(scenario="small", seed=3, condition="c1", n_responders=2)
    episode, store = _played(tmp_path, settings)
    frame = store.frame("play", statuses=("abandoned",))
    assert len(frame) == 1 and frame["steps"].iloc[0] == 0
    assert json.loads(frame["human"].iloc[0])["end"] == "in progress"
    view = episode.view()
    assert view["step"] == 0 and view["you"] == "responder_0"
    assert set(view["agents"]) == {"drone_0", "responder_0", "responder_1"}
    assert view["target"] in episode.tables.target_index  # the target it believes in
    assert sum(view["belief"]) == pytest.approx(1.0, abs=1e-3)
    drone = view["agents"]["drone_0"]
    assert view["drone_next"] in {drone, *episode.tables.neighbors[drone]}
    with pytest.raises(Refused, match="for step 4"):
        episode.move(Move(4, action="N"))
    with pytest.raises(Refused, match="unknown move"):
        episode.move(Move(0, action="NE"))
    episode.move(Move(0, action="stay"))
    after = store.frame("play", statuses=("abandoned",)).iloc[0]
    human = json.loads(after["human"])
    assert after["steps"] == 1 and human["actions"] == ["stay"] and human["refused"] == [1]
    assert human["reaction_ms"][0] >= 0
    # the drone moved as it said it would
    assert json.loads(after["trajectory"])[1][0] == view["drone_next"]
    _play_out(episode, lambda v: "stay")
    done = store.frame("play").iloc[0]
    assert done["status"] == "ok" and done["seed"] == episode_seed(3, 0)
    assert json.loads(done["human"])["end"] in ("found", "step limit")
    assert (done["participant"], done["condition"], done["role"]) == ("P01", "c1", "responder")
    assert done["responder"] == "human+goal_seeker"


def test_the_drones_intent_can_be_hidden_as_a_condition(tmp_path):
    shown, store = _played(tmp_path, PlaySettings(scenario="building"))
    hidden, _ = _played(tmp_path, PlaySettings(scenario="building", drone_intent=False),
                        store=store)
    assert hidden.key != shown.key and hidden.map_message()["drone_intent"] is False
    both = [shown.view(), hidden.view()]
    assert both[0]["belief"] is not None and both[0]["drone_next"] is not None
    assert both[1]["belief"] is None and "drone_next" not in both[1]
    assert both[1]["agents"] == both[0]["agents"]  # the same world, the drone still shown
    for episode in (shown, hidden):
        episode.move(Move(0, action="stay"))
    # the drone decides alike whether or not the person sees it
    assert list(hidden.episode.env.state()) == list(shown.episode.env.state())


def test_trials_count_per_configuration_and_seeds_follow_sweeps(tmp_path):
    settings = PlaySettings(scenario="small", seed=9)
    first, store = _played(tmp_path, settings, "P01")
    second, _ = _played(tmp_path, settings, "P01", store)
    other, _ = _played(tmp_path, settings, "P02", store)
    assert (first.trial, second.trial, other.trial) == (0, 1, 0)
    assert second.seed == episode_seed(9, 1) and other.seed == first.seed
    # the same world for both people: targets, starts and believed targets
    assert list(other.episode.env.state()) == list(first.episode.env.state())
    second.abandon("quit")
    row = store.frame("play", statuses=("abandoned",))
    assert json.loads(row[row["trial"] == 1]["human"].iloc[0])["end"] == "quit"


@pytest.mark.parametrize("role", ["responder", "drone"])
def test_a_played_episode_replays_exactly(tmp_path, role):
    settings = PlaySettings(scenario="building", role=role, n_responders=2,
                            policy={"name": "pomcp", "simulations": 30},
                            responder={"model": "noisy_rational", "beta": 1.5})
    episode, store = _played(tmp_path, settings)
    rng = np.random.default_rng(0)
    for _ in range(25):
        if episode.done:
            break
        view = episode.view()
        moves = sorted(view["moves"])
        episode.move(Move(view["step"], action=moves[int(rng.integers(len(moves)))]))
    episode.abandon("page closed")
    key = episode.episode_key
    task, stored = find_task(store, key)
    frames = replay_frames(task, stored)  # raises if the replay differs from the record
    assert len(frames) == len(stored)
    if role == "drone":
        assert episode.view()["belief"] is None
        assert task.config["policy"] == {"name": "human"}


def test_a_person_plays_beside_a_two_drone_fleet_and_the_episode_replays(tmp_path):
    settings = PlaySettings(scenario="building", n_responders=2, drones=2)
    episode, store = _played(tmp_path, settings)
    first = episode.view()
    assert {"drone_0", "drone_1", "responder_0", "responder_1"} == set(first["agents"])
    assert set(first["drones_next"]) == {"drone_0", "drone_1"}
    assert first["drone_next"] == first["drones_next"]["drone_0"]
    assert len(first["belief"]) == len(episode.tables.target_index)
    rng = np.random.default_rng(1)
    apart = 0
    for _ in range(25):
        if episode.done:
            break
        view = episode.view()
        apart += view["agents"]["drone_0"] != view["agents"]["drone_1"]
        moves = sorted(view["moves"])
        episode.move(Move(view["step"], action=moves[int(rng.integers(len(moves)))]))
    assert apart > 0  # the coordinated drones parted
    episode.abandon("page closed")
    task, stored = find_task(store, episode.episode_key)
    assert task.config["drones"] == 2 and task.config["policy"] == {
        "name": "coordinated", "drone": {"name": "watch"}}
    again = play_task(task, recorded=stored)
    assert [list(s) for s in again.trajectory] == [list(s) for s in stored]
    frames = replay_frames(task, stored)  # raises if the replay differs from the record
    assert len(frames) == len(stored)


def test_a_person_flies_one_drone_of_a_fleet_and_the_episode_replays(tmp_path):
    """The person flies drone_0, a coordinated drone flies drone_1 reading what both see;
    the page shows both drones, drone_1's next move and the fleet's belief, and the stored
    episode plays again from its seed and the person's moves."""
    settings = PlaySettings(scenario="building", role="drone", drones=2, sensor_range=1)
    episode, store = _played(tmp_path, settings)
    first = episode.view()
    assert first["you"] == "drone_0" and {"drone_0", "drone_1"} <= set(first["agents"])
    assert set(first["drones_next"]) == {"drone_1"}
    assert sum(first["belief"]) == pytest.approx(1.0, abs=1e-3)
    tb = episode.tables
    for _ in range(20):  # the person stays at the start: the fleet's drone searches
        if episode.done:
            break
        view = episode.view()
        assert view["agents"]["drone_1"] == episode.episode.state().drones[1]
        for r, node in enumerate(episode._drone_view().responders):  # the fleet's sightings
            assert view["agents"][f"responder_{r}"] == (node if node >= 0 else None)
        episode.move(Move(view["step"], action="stay"))
    state = episode.episode.state()
    assert state.drones[0] == tb.index[episode.scenario.drone_start]
    assert state.drones[1] != state.drones[0]  # drone_1 flew on its own
    episode.abandon("page closed")
    task, stored = find_task(store, episode.episode_key)
    assert task.config["drones"] == 2 and task.config["play"]["role"] == "drone"
    assert task.config["policy"] == {"name": "coordinated", "drone": {"name": "watch"}}
    again = play_task(task, recorded=stored)
    assert [list(s) for s in again.trajectory] == [list(s) for s in stored]
    assert len(replay_frames(task, stored)) == len(stored)


def test_the_drone_role_shows_only_what_the_drone_sees(tmp_path):
    settings = PlaySettings(scenario="building", role="drone", sensor_range=1)
    episode, _ = _played(tmp_path, settings)
    _play_out(episode, lambda v: "stay" if episode.step > 30 else sorted(v["moves"])[0])
    tb = episode.tables
    state = episode.episode.env.state()
    picture = episode.over_message()
    responder = picture["agents"]["responder_0"]
    seen = tb.within(int(state[0]), int(state[1]), 1)
    assert (responder is not None) == seen


def test_human_slots_need_their_moves(tmp_path):
    scenario = make_scenario("small")
    with pytest.raises(ValueError, match="played by a person"):
        run_episode(scenario, make_policy("sweep"), [HUMAN], seed=0,
                    assumed_models=["goal_seeker"])
    with pytest.raises(ValueError, match="not a neighbour"):
        recorded_actions(scenario, [[12, 0, 0, 0], [12, 24, 0, 0]], ["responder_0"])


def test_settings_refuse_what_cannot_run():
    with pytest.raises(ValueError, match="role must be"):
        PlaySettings(role="pilot")
    with pytest.raises(ValueError, match=r"participant .* not allowed"):
        PlaySettings(participant="../x")
    with pytest.raises(ValueError, match="step_time_limit_s"):
        PlaySettings(step_time_limit_s=0)
    with pytest.raises(ExperimentError, match="unknown responder model"):
        PlaySettings(responder="nobody").base_config()


def test_a_store_from_before_people_played_opens(tmp_path):
    path = tmp_path / "old.sqlite"
    db = sqlite3.connect(path)
    db.execute("""CREATE TABLE episodes (experiment TEXT NOT NULL, config_hash TEXT NOT NULL,
        trial INTEGER NOT NULL, status TEXT NOT NULL, config TEXT NOT NULL, seed INTEGER NOT
        NULL, version TEXT NOT NULL, success INTEGER, steps INTEGER, robs INTEGER,
        total_reward REAL, plan_ms_per_step REAL, sims_per_s REAL, trajectory TEXT, error TEXT,
        attempts INTEGER NOT NULL, finished_at REAL NOT NULL,
        PRIMARY KEY (experiment, config_hash, trial))""")
    db.commit()
    db.close()
    with ResultsStore(path) as store:
        PlayedEpisode(PlaySettings(), PlaySettings().base_config(), "P01", store)
        assert len(store.frame("play", statuses=("abandoned",))) == 1


# -- the protocol ------------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=300), st.binary(max_size=50),
                 st.recursive(st.none() | st.booleans() | st.integers() | st.text(max_size=20),
                              lambda inner: st.lists(inner, max_size=4)
                              | st.dictionaries(st.text(max_size=10), inner, max_size=4),
                              max_leaves=10).map(json.dumps)))
@example('{"type": []}')  # a type that is no name (it once crashed the parser)
def test_any_message_is_parsed_or_refused(text):
    try:
        message = parse_message(text)
    except Refused as exc:
        assert str(exc)
        return
    assert isinstance(message, Start | Move | Quit)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=80))
def test_participant_ids_are_plain_names(text):
    try:
        message = parse_message(json.dumps({"type": "start", "participant": text}))
    except Refused:
        assert not ID_PATTERN.fullmatch(text.strip())
        return
    if message.participant is None:
        assert not text.strip()  # a blank id: the server's own, or the page is asked
    else:
        assert ID_PATTERN.fullmatch(message.participant)
        assert "/" not in message.participant and ".." not in message.participant[:2]


@given(st.integers(0, 500), st.sampled_from(["N", "E", "S", "W", "stay"]))
def test_valid_moves_parse(step, action):
    assert parse_message(json.dumps({"type": "move", "step": step, "action": action})) == \
        Move(step, action=action)


# -- fitting people ----------------------------------------------------------------------------
def _simulated_people(tmp_path, model, episodes: int, seed: int):
    """Episodes "played" by ``model`` through the session, as a person's moves."""
    settings = PlaySettings(scenario="building", policy={"name": "sweep"})
    store = ResultsStore(tmp_path / "people.sqlite")
    scenario = load_scenario(settings.base_config()["scenario"])
    compiled = model.compile(scenario)
    rng = np.random.default_rng(seed)
    for e in range(episodes):
        episode, _ = _played(tmp_path, settings, f"P{e % 2}", store)
        k = scenario.tables.candidate_of(episode.view()["target"])

        def choose(view, k=k):
            action, _, _ = compiled.sample(k, 0, view["node"], float(rng.random()))
            return scenario.tables.action_names[action]
        _play_out(episode, choose)
    return store


def test_models_are_ranked_with_aic_and_bic(tmp_path):
    truth = responders.make("goal_seeker", p_still=0.35, p_direct=0.9)
    store = _simulated_people(tmp_path, truth, 16, seed=4)
    trajectories = human_trajectories(store)
    assert len(trajectories) == 16 and {t.participant for t in trajectories} == {"P0", "P1"}
    table, configs = fit_table(trajectories, ["random_walk", "goal_seeker", "lazy"], "bic")
    assert table["model"].iloc[0] == "goal_seeker"
    assert configs[0]["config"]["model"] == "goal_seeker"
    for row in table.itertuples():
        assert row.aic == pytest.approx(2 * row.k - 2 * row.log_lik)
        assert row.bic == pytest.approx(row.k * math.log(row.steps) - 2 * row.log_lik)
    assert table["d_bic"].iloc[0] == 0 and (table["d_bic"].iloc[1:] > 0).all()
    walk = table[table["model"] == "random_walk"].iloc[0]
    by_hand = sum(responders.log_likelihood(responders.make("random_walk"), t.scenario,
                                            [(t.nodes, t.target)]) for t in trajectories)
    assert walk["log_lik"] == pytest.approx(by_hand) and walk["params"] == "-"


def test_a_model_that_cannot_explain_a_step_scores_minus_infinity(tmp_path):
    """A person who walks to their target and steps off it again: the goal seeker stays at
    its goal, so it cannot produce that step."""
    settings = PlaySettings(scenario="building", policy={"name": "sweep"})
    episode, store = _played(tmp_path, settings)
    tb = episode.tables

    def choose(view):
        if view["node"] == view["target"]:
            return next(a for a in sorted(view["moves"]) if a != "stay")
        k = tb.candidate_of(view["target"])
        return tb.action_names[int(tb.next_hop[k, view["node"]])]
    _play_out(episode, choose)
    table, _ = fit_table(human_trajectories(store), ["goal_seeker", "random_walk"])
    seeker = table[table["model"] == "goal_seeker"].iloc[0]
    nodes = human_trajectories(store)[0].nodes
    assert nodes.index(human_trajectories(store)[0].target) < len(nodes) - 1  # stepped off
    assert seeker["log_lik"] == -math.inf and seeker["impossible"] == 1
    assert math.isinf(seeker["aic"]) and list(table["model"]) == ["random_walk", "goal_seeker"]
    # with lapses the goal seeker explains the stray step, and wins
    fitted = tmp_path / "fitted.json"
    result = CliRunner().invoke(main, ["fit", str(tmp_path / "p.sqlite"), "--lapses",
                                       "--models", "goal_seeker,random_walk", "--json",
                                       "--out", str(fitted)])
    assert result.exit_code == 0, result.output
    ranked = json.loads(result.stdout)
    assert ranked[0]["model"] == "lapse(goal_seeker)" and ranked[0]["impossible"] == 0
    assert json.loads(fitted.read_text())["model"] == "lapse"


def test_fitted_model_files_drive_sweeps_and_refuse_bad_files(tmp_path):
    fitted = tmp_path / "fitted.json"
    fitted.write_text(json.dumps({"model": "goal_seeker", "p_still": 0.2}))
    spec = {"name": "x", "trials": 1, "scenarios": ["small"], "responders": ["goal_seeker"],
            "policies": ["greedy"], "assumed": ["fitted.json"]}
    experiment = Experiment.from_dict(spec, base_dir=tmp_path)
    assert experiment.configs[0]["assumed"][0]["p_still"] == 0.2
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(ExperimentError, match=r"broken\.json.*not valid JSON"):
        Experiment.from_dict({**spec, "assumed": ["broken.json"]}, base_dir=tmp_path)
    with pytest.raises(ExperimentError, match=r"missing\.json.*does not exist"):
        Experiment.from_dict({**spec, "assumed": ["missing.json"]}, base_dir=tmp_path)
    file = tmp_path / "exp.yml"  # JSON is YAML
    file.write_text(json.dumps({**spec, "assumed": [True]}))
    result = CliRunner().invoke(main, ["sweep", str(file), "--out", str(tmp_path / "s.sqlite"),
                                       "--backend", "serial", "--assumed", str(fitted)])
    assert result.exit_code == 0, result.output
    with ResultsStore(tmp_path / "s.sqlite") as store:
        config = json.loads(store.frame("x")["config"].iloc[0])
    assert config["assumed"][0]["p_still"] == 0.2
    bad = CliRunner().invoke(main, ["run", "--assumed", str(tmp_path / "broken.json")])
    assert bad.exit_code != 0 and "not valid JSON" in bad.output


def test_a_person_playing_a_responder_sees_the_marked_hazards_and_harm_is_recorded(tmp_path):
    """With hazards, the person's view carries the marked cells and everyone's harm so far,
    and the stored row the episode's harm; walking straight into a hazard the drone has not
    marked harms the person once."""
    settings = PlaySettings(scenario="building", seed=4, hazards="uniform:0.3",
                            sensor_range=1, policy={"name": "scout"})
    episode, store = _played(tmp_path, settings)
    assert episode.map_message()["hazards"] is True
    harmed_seen = 0
    while not episode.done:
        view = episode.view()
        env = episode.episode.env
        assert view["hazards"] == sorted(env.marked)
        assert view["harm"]["responder_0"] == env.harm_counts[0]
        harmed_seen = max(harmed_seen, view["harm"]["responder_0"])
        # the person walks onto a hazard it cannot see where one lies beside it, else stays
        risky = [name for name, node in view["moves"].items()
                 if node in env.hazard_cells and node not in env.marked]
        episode.move(Move(view["step"], action=risky[0] if risky else "stay"))
    row = store.frame("play").iloc[0]
    assert row["hazards"] == "uniform 0.3"
    assert harmed_seen >= 1  # it did walk into one
    assert int(row["harms"]) == len(episode.episode.env.harms) >= harmed_seen


def test_a_person_is_shown_what_the_drone_s_camera_covers(tmp_path):
    """With a camera, each view carries the cells the drone's sensor covers from where it
    is (line of sight: nothing behind a wall), and the stored configuration the camera."""
    settings = PlaySettings(scenario="building", seed=2, sensor_range=6, detection_prob=0.9,
                            sensor={"kind": "los", "confirm_range": 2},
                            policy={"name": "sweep"})
    episode, store = _played(tmp_path, settings)
    assert episode.map_message()["view"] is True
    env = episode.episode.env
    for _ in range(3):
        view = episode.view()
        drone = view["agents"]["drone_0"]
        assert view["view"] == sorted(env.sensor.reach(env.tables, drone))
        assert drone in view["view"]
        episode.move(Move(view["step"], action="stay"))
    config = json.loads(store.frame("play", statuses=("abandoned",)).iloc[0]["config"])
    assert config["sensor"] == {"kind": "los", "confirm_range": 2}
    plain = PlaySettings(scenario="small", seed=2)
    assert _played(tmp_path, plain, store=store)[0].map_message()["view"] is False
