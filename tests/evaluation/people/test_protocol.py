"""The play server at the protocol level, over a real WebSocket: bad messages are refused and
the server keeps serving, every episode (finished, abandoned, timed out) is stored, and a
model fitted to "people" recorded through this path recovers their parameter."""

from __future__ import annotations

import json
import math
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from click.testing import CliRunner

import responders
from evaluation.cli import main
from evaluation.results.store import ResultsStore
from evaluation.specification.scenarios import load_scenario
from evaluation.specification.seeds import episode_seed
from play_server import need_web_extra, play_server, recv, socket_url

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(autouse=True)
def _web_extra():
    need_web_extra()


def _connect(url: str, **options):
    from websockets.sync.client import connect

    return connect(socket_url(url), open_timeout=20, **options)


def _start(ws, participant: str | None = None) -> tuple[dict, dict]:
    ws.send(json.dumps({"type": "start"} if participant is None else
                       {"type": "start", "participant": participant}))
    return recv(ws, "map"), recv(ws, "state")


def test_bad_messages_are_refused_and_the_server_keeps_serving(tmp_path):
    store = tmp_path / "play.sqlite"
    with play_server(store, "--participant", "P01") as url, _connect(url) as ws:
        assert recv(ws)["type"] == "welcome"
        bad = {
            "not json": "not JSON", "[1, 2]": "JSON object", '{"type": "fly"}': "unknown "
            "message type", '{"type": "move", "step": 0, "action": "N"}': "no episode",
            '{"type": "start", "participant": "P01", "file": "/etc/passwd"}': "unknown "
            "field", '{"type": "start", "participant": "P02"}': "records participant 'P01'",
        }
        for text, reason in bad.items():
            ws.send(text)
            reply = recv(ws)
            assert reply["type"] == "refused" and reason in reply["reason"], (text, reply)
        ws.send(b'{"type": "quit"}')
        assert "JSON text" in recv(ws, "refused")["reason"]
        _, state = _start(ws)
        for move, reason in (({"action": "NE"}, "unknown move 'NE'"),
                             ({"node": 10 ** 6}, "not next to you"),
                             ({"action": "N", "node": 1}, "exactly one"),
                             ({"action": "N", "step": 7}, "for step 7"),
                             ({"action": "N", "step": True}, "'step' must be")):
            ws.send(json.dumps({"type": "move", "step": state["step"], **move}))
            assert reason in recv(ws, "refused")["reason"], move
        blocked = [a for a in ("N", "E", "S", "W") if a not in state["moves"]]
        if blocked:  # a wall (or the map's edge) next to the start
            ws.send(json.dumps({"type": "move", "step": 0, "action": blocked[0]}))
            assert "blocked" in recv(ws, "refused")["reason"]
        ws.send(json.dumps({"type": "start"}))
        assert "episode is running" in recv(ws, "refused")["reason"]
        # the episode still plays after all that
        while state["type"] == "state":
            ws.send(json.dumps({"type": "move", "step": state["step"], "action": "stay"}))
            state = recv(ws)
            assert state["type"] in ("state", "over"), state
        assert state["outcome"] in ("found", "step limit")
        ws.send("x" * 5000)  # over the frame limit: this connection closes, not the server
        from websockets.exceptions import ConnectionClosedError

        with pytest.raises(ConnectionClosedError, match=r"1009"):
            recv(ws)
        with _connect(url) as again:  # and serves the next tab
            assert recv(again)["type"] == "welcome"
            _start(again)
    with ResultsStore(store) as db:
        frame = db.frame("play", statuses=("ok", "abandoned"))
    assert sorted(frame["status"]) == ["abandoned", "ok"]  # the second tab left unfinished
    finished = frame[frame["status"] == "ok"].iloc[0]
    human = json.loads(finished["human"])
    assert human["refused"][0] == 2 + (1 if blocked else 0)  # NE, the far node, the wall
    assert human["actions"] == ["stay"] * finished["steps"]


def test_other_origins_and_hosts_are_refused(tmp_path):
    with play_server(tmp_path / "p.sqlite", "--participant", "P01") as url:
        from websockets.exceptions import InvalidStatus

        with pytest.raises(InvalidStatus, match=r"HTTP 403"), \
                _connect(url, origin="http://evil.example") as ws:
            recv(ws)
        with _connect(url, origin=url.rstrip("/")) as ws:  # the page's own origin plays
            assert recv(ws)["type"] == "welcome"
        port = url.rstrip("/").rsplit(":", 1)[1]
        rebound = urllib.request.Request(url, headers={"Host": f"evil.example:{port}"})
        with pytest.raises(urllib.error.HTTPError, match="400"):
            urllib.request.urlopen(rebound, timeout=10)
        with urllib.request.urlopen(url, timeout=10) as page:
            assert "airsar play" in page.read().decode()
            assert "default-src 'self'" in page.headers["Content-Security-Policy"]


def test_participant_ids_from_the_page_are_checked(tmp_path):
    store = tmp_path / "p.sqlite"
    with play_server(store) as url, _connect(url) as ws:
        assert recv(ws)["participant_fixed"] is False
        for bad in ("../../etc/passwd", "a b", "", "x" * 65, "<script>", "P01;DROP"):
            ws.send(json.dumps({"type": "start", "participant": bad}))
            reason = recv(ws, "refused")["reason"]
            assert "not allowed" in reason or "give a participant" in reason, (bad, reason)
        _start(ws, "  P-07.b  ")
        ws.send(json.dumps({"type": "quit"}))
        left = recv(ws, "over")
        assert left["outcome"] == "quit" and left["episode"].endswith(":0")
        _, state = _start(ws, "P-07.b")  # and plays on
        assert state["trial"] == 1
    with ResultsStore(store) as db:
        frame = db.frame("play", statuses=("ok", "abandoned"))
    assert list(frame["participant"]) == ["P-07.b", "P-07.b"]
    assert [json.loads(h)["end"] for h in frame["human"]] == ["quit", "page closed"]
    assert not list(tmp_path.glob("*etc*"))


def test_abandoned_timed_out_and_parallel_episodes_are_stored(tmp_path):
    store = tmp_path / "p.sqlite"
    fitted = tmp_path / "fitted.json"
    fitted.write_text(json.dumps({"model": "goal_seeker", "p_still": 0.25}))
    args = ("--participant", "P01", "--condition", "pilot", "--step-time-limit", "0.4",
            "--seed", "5", "--responders", "2", "--assumed", str(fitted))
    with play_server(store, *args) as url:
        with _connect(url) as first, _connect(url) as second:
            recv(first), recv(second)
            _, a = _start(first)
            _, b = _start(second)
            assert {a["trial"], b["trial"]} == {0, 1}  # two tabs, two trials
            assert len(a["agents"]) == 3
            first.send(json.dumps({"type": "move", "step": 0, "action": "stay"}))
            assert recv(first, "state")["step"] == 1
            assert recv(second, "timeout")["step"] == 0  # nobody moved in the second tab
            assert recv(second, "state")["step"] == 1
        # both tabs closed mid-episode
        time.sleep(0.5)
    with ResultsStore(store) as db:
        frame = db.frame("play", statuses=("ok", "abandoned"))
    assert sorted(frame["trial"]) == [0, 1]
    assert set(frame["status"]) == {"abandoned"}
    assert set(frame["condition"]) == {"pilot"} and set(frame["role"]) == {"responder"}
    for row in frame.itertuples():
        assert [m["p_still"] for m in json.loads(row.config)["assumed"]] == [0.25, 0.25]
        human = json.loads(row.human)
        trajectory = json.loads(row.trajectory)
        assert row.seed == episode_seed(5, row.trial)
        assert human["end"] == "page closed"
        assert len(trajectory) == len(human["actions"]) + 1 == row.steps + 1
        assert len(trajectory[0]) == 2 + 2 * 2
    timed = frame[frame["trial"] == b["trial"]].iloc[0]
    human = json.loads(timed["human"])
    assert human["timed_out"][0] is True and human["actions"][0] == "stay"
    assert human["reaction_ms"][0] == pytest.approx(400.0)
    key = f"play:{timed['config_hash']}:{timed['trial']}"
    result = CliRunner().invoke(main, ["replay", str(store), "--episode", key, "--out",
                                       str(tmp_path / "abandoned.gif")])
    assert result.exit_code == 0, result.output
    assert "frames written" in result.output


def test_episodes_open_when_the_server_stops_are_kept(tmp_path):
    store = tmp_path / "p.sqlite"
    with play_server(store, "--participant", "P01") as url:
        ws = _connect(url)
        recv(ws)
        _start(ws)
        ws.send(json.dumps({"type": "move", "step": 0, "action": "stay"}))
        recv(ws, "state")
    ws.close()  # the server stopped (Ctrl-C) while the tab was still playing
    with ResultsStore(store) as db:
        row = db.frame("play", statuses=("abandoned",)).iloc[0]
    assert row["steps"] == 1 and json.loads(row["human"])["end"] == "server stopped"


def _bot_episode(ws, model, scenario, rng, use_nodes: bool) -> int:
    """Play one episode as ``model`` would; returns the steps played."""
    compiled = model.compile(scenario)
    _, state = _start(ws)
    k = scenario.tables.candidate_of(state["target"])
    steps = 0
    while state["type"] == "state":
        action, node, _ = compiled.sample(k, 0, state["node"], float(rng.random()))
        name = scenario.tables.action_names[action]
        move = {"node": node} if use_nodes else {"action": name}
        ws.send(json.dumps({"type": "move", "step": state["step"], **move}))
        state = recv(ws)
        steps += 1
    assert state["type"] == "over", state
    return steps


def test_fit_recovers_p_still_of_people_recorded_through_the_server(tmp_path):
    store = tmp_path / "study.sqlite"
    scenario = load_scenario({"preset": "building", "connectivity": 4})
    truth = responders.make("goal_seeker", p_still=0.3)
    rng = np.random.default_rng(11)
    for person in ("P01", "P02"):
        args = ("--scenario", "building", "--participant", person, "--policy", "sweep")
        with play_server(store, *args) as url, _connect(url) as ws:
            recv(ws)
            for episode in range(6):
                _bot_episode(ws, truth, scenario, rng, use_nodes=episode % 2 == 1)
    fitted = tmp_path / "fitted.json"
    result = CliRunner().invoke(main, ["fit", str(store), "--per-participant", "--json",
                                       "--out", str(fitted)])
    assert result.exit_code == 0, result.output
    table = json.loads(result.stdout)
    pooled = [r for r in table if r["participant"] == "all"]
    assert {r["participant"] for r in table} == {"all", "P01", "P02"}
    best = pooled[0]
    assert best["model"] == "goal_seeker"  # ranked first by AIC
    assert best["k"] == 2 and best["aic"] == pytest.approx(4 - 2 * best["log_lik"])
    assert best["bic"] == pytest.approx(2 * math.log(best["steps"]) - 2 * best["log_lik"])
    config = json.loads(fitted.read_text())
    p_still, se = (float(x) for x in best["params"].split(",")[0].split("=")[1].split("±"))
    assert config["model"] == "goal_seeker" and config["p_still"] == pytest.approx(p_still,
                                                                                   abs=1e-3)
    # a Bernoulli(0.3) stay/move choice on each step off the goal: se about sqrt(0.21 / n)
    assert 0 < se < 0.06
    assert abs(config["p_still"] - 0.3) <= 4 * se
    for person in ("P01", "P02"):
        assert json.loads((tmp_path / f"fitted.{person}.json").read_text())["model"]
    # the fitted model drives the drone
    run = CliRunner().invoke(main, ["run", "--scenario", "building", "--episodes", "2",
                                    "--assumed", str(fitted), "--json"])
    assert run.exit_code == 0, run.output
    assert json.loads(run.stdout)["assumed"] == config


def test_the_command_refuses_what_cannot_run(tmp_path):
    import socket

    runner = CliRunner()
    out = str(tmp_path / "p.sqlite")
    for args, reason in ((["--participant", "../x"], "is not allowed"),
                         (["--role", "drone", "--sims", "10"], "--sims: the person flies"),
                         (["--responder", "nobody"], "unknown responder model 'nobody'"),
                         (["--assumed", str(tmp_path / "none.json")], "does not exist"),
                         (["--scenario", "nowhere.map"], "no map file at")):
        result = runner.invoke(main, ["play", "--no-browser", "--out", out, *args])
        assert result.exit_code != 0 and reason in result.output, (args, result.output)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        result = runner.invoke(main, ["play", "--no-browser", "--out", out, "--port", port])
    assert result.exit_code != 0 and "cannot listen on 127.0.0.1:" in result.output
    for args, reason in ((["--models", "nobody"], "unknown responder model"),
                         (["--experiment", "other"], "no responder trajectories")):
        result = runner.invoke(main, ["fit", out, *args])
        assert result.exit_code != 0 and reason in result.output, (args, result.output)


@pytest.mark.slow
def test_bench_play_prints_what_a_person_waits_for():
    result = CliRunner().invoke(main, ["bench", "play", "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)
    assert [r["case"] for r in rows] == ["building, recommended", "random64, recommended",
                                         "large, POMCP 1000 sims"]
    for row in rows:
        assert row["steps"] >= 1 and 0 < row["median_ms"] <= row["p90_ms"] <= row["max_ms"]
