"""The results store: an embedded SQLite database with one row per finished episode.

Rows are written by the driver alone, the moment an episode finishes (WAL mode, one commit per
row), keyed by (experiment, config hash, trial): a sweep stopped at any point and started again
runs only what is missing and loses nothing. Errors are rows too (status ``error``, with the
traceback), so a failing configuration is visible rather than silently absent.

Episodes people play (``airsar play``) are rows of the same table: their configuration names
the person's slot, and the ``human`` column holds what the person did at each step (action,
reaction time, time-outs). Their row is written when the episode starts and after every step,
with status ``abandoned`` until the episode ends (then ``ok``), so an episode left unfinished,
even by a server that was killed, stays in the store as far as it went.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import pandas as pd

from airsar_marl import CONNECTIVITIES
from airsar_marl.hazards import parse_hazards
from responders import model_label

SCHEMA = """
CREATE TABLE IF NOT EXISTS episodes (
    experiment TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    trial INTEGER NOT NULL,
    status TEXT NOT NULL,
    config TEXT NOT NULL,
    seed INTEGER NOT NULL,
    version TEXT NOT NULL,
    success INTEGER,
    steps INTEGER,
    robs INTEGER,
    total_reward REAL,
    plan_ms_per_step REAL,
    sims_per_s REAL,
    harms INTEGER,
    trajectory TEXT,
    human TEXT,
    played TEXT,
    replay TEXT,
    error TEXT,
    attempts INTEGER NOT NULL,
    finished_at REAL NOT NULL,
    PRIMARY KEY (experiment, config_hash, trial)
)
"""
METRICS = ("success", "steps", "robs", "total_reward", "plan_ms_per_step", "sims_per_s",
           "harms")
#: Row statuses: finished, failed (with a traceback), or played by a person and not finished.
STATUSES = ("ok", "error", "abandoned")
#: Fields of a played episode's configuration that become columns of :meth:`frame`.
PLAY_FIELDS = ("participant", "condition", "role")


class ResultsStore:
    """Open (or create) the store at ``path``. Threads may share one store (the play server's
    sessions do): its writes are serialised."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)
        self._lock = threading.Lock()
        try:
            self._db = sqlite3.connect(self.path, timeout=30, check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute(SCHEMA)
            columns = {row[1] for row in self._db.execute("PRAGMA table_info(episodes)")}
            for column, kind in (("human", "TEXT"), ("played", "TEXT"), ("replay", "TEXT"),
                                 ("harms", "INTEGER")):  # stores from before they were kept
                if column not in columns:
                    self._db.execute(f"ALTER TABLE episodes ADD COLUMN {column} {kind}")
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{self.path}: not a results store ({exc})") from None

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def finished(self, experiment: str) -> set[tuple[str, int]]:
        """(config hash, trial) of the episodes that finished without error."""
        rows = self._db.execute("SELECT config_hash, trial FROM episodes WHERE experiment = ? "
                                "AND status = 'ok'", (experiment,))
        return {(h, int(t)) for h, t in rows}

    def write(self, row: Mapping[str, Any]) -> None:
        """Insert or replace one episode's row, committed at once."""
        with self._lock, self._db:
            self._insert(row, replace=True)

    def reserve_trial(self, row: Mapping[str, Any], seed_of: Callable[[int], int]) -> int:
        """Store ``row`` under the next trial number of its configuration, with that trial's
        seed (``seed_of(trial)``), and return the number. Atomic across processes, so people
        playing one configuration at once (in tabs, or from several servers on one store)
        never share a trial."""
        with self._lock:
            return self._reserve(row, seed_of)

    def _reserve(self, row: Mapping[str, Any], seed_of: Callable[[int], int]) -> int:
        try:
            self._db.execute("BEGIN IMMEDIATE")
            (last,) = self._db.execute(
                "SELECT MAX(trial) FROM episodes WHERE experiment = ? AND config_hash = ?",
                (row["experiment"], row["config_hash"])).fetchone()
            trial = 0 if last is None else int(last) + 1
            self._insert({**row, "trial": trial, "seed": seed_of(trial)}, replace=False)
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        return trial

    def _insert(self, row: Mapping[str, Any], replace: bool) -> None:
        if row["status"] not in STATUSES:
            raise ValueError(f"row status {row['status']!r}: use one of {', '.join(STATUSES)}")
        human, played, replay = row.get("human"), row.get("played"), row.get("replay")
        values = {
            "experiment": row["experiment"], "config_hash": row["config_hash"],
            "trial": int(row["trial"]), "status": row["status"],
            "config": json.dumps(row["config"], sort_keys=True), "seed": int(row["seed"]),
            "version": row["version"], "trajectory": json.dumps(row.get("trajectory")),
            "human": None if human is None else json.dumps(human),
            "played": None if played is None else json.dumps(played, sort_keys=True),
            "replay": None if replay is None else json.dumps(replay),
            "error": row.get("error"), "attempts": int(row.get("attempts", 1)),
            "finished_at": time.time(),
            **{m: row.get(m) for m in METRICS},
        }
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        verb = "INSERT OR REPLACE" if replace else "INSERT"
        self._db.execute(f"{verb} INTO episodes ({names}) VALUES ({marks})",
                         tuple(values.values()))

    def frame(self, experiment: str | None = None, include_errors: bool = False,
              statuses: tuple[str, ...] | None = None) -> pd.DataFrame:
        """The episodes as a DataFrame, the configuration spread into columns: finished ones
        (``statuses`` says which others; ``include_errors`` means every status)."""
        query = "SELECT * FROM episodes"
        clauses, params = [], []
        if experiment is not None:
            clauses.append("experiment = ?")
            params.append(experiment)
        if statuses is None and not include_errors:
            statuses = ("ok",)
        if statuses is not None:
            for status in statuses:
                if status not in STATUSES:
                    raise ValueError(f"status {status!r}: use one of {', '.join(STATUSES)}")
            clauses.append(f"status IN ({', '.join('?' for _ in statuses)})")
            params += list(statuses)
        if clauses:
            query += " WHERE " + " AND ".join(clauses)
        frame = pd.read_sql_query(query + " ORDER BY experiment, config_hash, trial", self._db,
                                  params=params)
        configs = [json.loads(c) for c in frame["config"]]
        frame["scenario"] = [scenario_label(c["scenario"]) for c in configs]
        frame["policy"] = [policy_label(c["policy"]) for c in configs]
        frame["responder"] = ["+".join(model_label(m) for m in c["responders"])
                              for c in configs]
        frame["assumed"] = ["+".join(model_label(m) for m in c["assumed"]) for c in configs]
        frame["n_responders"] = [len(c["responders"]) for c in configs]
        frame["hazards"] = [hazards_label(c.get("hazards")) for c in configs]
        frame["drones"] = [int(c.get("drones", 1)) for c in configs]
        frame["share"] = [c.get("share", "-") for c in configs]
        frame["id"] = [short_id(h) for h in frame["config_hash"]]
        for field in PLAY_FIELDS:
            frame[field] = [c.get("play", {}).get(field) for c in configs]
        frame["success"] = frame["success"].astype("boolean")
        return frame

    def export(self, out: str | os.PathLike, experiment: str | None = None) -> None:
        """Write the episodes to CSV (``.csv``) or Parquet (``.parquet``)."""
        out = os.fspath(out)
        frame = self.frame(experiment)
        if out.endswith(".csv"):
            frame.to_csv(out, index=False)
        elif out.endswith(".parquet"):
            try:
                frame.to_parquet(out, index=False)
            except ImportError as exc:
                raise ValueError(f"writing Parquet needs pyarrow ({exc}); "
                                 "pip install 'airsar-marl[parquet]', or export to .csv") \
                    from None
        else:
            raise ValueError(f"export to {out!r}: use a .csv or .parquet file name")

    def count(self, experiment: str) -> dict[str, int]:
        rows = self._db.execute("SELECT status, COUNT(*) FROM episodes WHERE experiment = ? "
                                "GROUP BY status", (experiment,))
        return {status: int(n) for status, n in rows}


#: how many characters of a configuration's hash name it in tables (``replay ID:TRIAL``)
ID_LENGTH = 8


def short_id(config_hash: str) -> str:
    """A configuration's short id: the start of its hash, which ``replay`` takes."""
    return config_hash[:ID_LENGTH]


def scenario_label(spec: Mapping[str, Any]) -> str:
    """A scenario entry as a label: ``small`` (with the default connectivity, however the
    entry says it), ``small(connectivity=8)``, ``den520d(targets=6)``."""
    base = spec.get("preset") or os.path.splitext(os.path.basename(spec["map"]))[0]
    extra = ",".join(f"{k}={v}" for k, v in sorted(spec.items()) if k not in ("preset", "map")
                     and not (k == "connectivity" and v == CONNECTIVITIES[0]))  # the default
    return f"{base}({extra})" if extra else base


def hazards_label(spec: Mapping[str, Any] | None) -> str:
    """A configuration's hazard layer as a label (``-`` without hazards)."""
    layer = parse_hazards(spec)
    return "-" if layer is None else layer.label()


def policy_label(spec: Mapping[str, Any]) -> str:
    """A policy entry as a label naming every parameter:
    ``pomcp(exploration=chES,simulations=100)``."""
    params = {k: v for k, v in spec.items() if k != "name"}
    if not params:
        return spec["name"]
    return spec["name"] + "(" + ",".join(f"{k}={v}" for k, v in sorted(params.items())) + ")"
