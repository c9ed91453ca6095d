"""The results store: an embedded SQLite database with one row per finished episode.

Rows are written by the driver alone, the moment an episode finishes (WAL mode, one commit per
row), keyed by (experiment, config hash, trial): a sweep stopped at any point and started again
runs only what is missing and loses nothing. Errors are rows too (status ``error``, with the
traceback), so a failing configuration is visible rather than silently absent.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from collections.abc import Mapping
from typing import Any

import pandas as pd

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
    trajectory TEXT,
    error TEXT,
    attempts INTEGER NOT NULL,
    finished_at REAL NOT NULL,
    PRIMARY KEY (experiment, config_hash, trial)
)
"""
METRICS = ("success", "steps", "robs", "total_reward", "plan_ms_per_step", "sims_per_s")


class ResultsStore:
    """Open (or create) the store at ``path``."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)
        try:
            self._db = sqlite3.connect(self.path, timeout=30)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute(SCHEMA)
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
        values = {
            "experiment": row["experiment"], "config_hash": row["config_hash"],
            "trial": int(row["trial"]), "status": row["status"],
            "config": json.dumps(row["config"], sort_keys=True), "seed": int(row["seed"]),
            "version": row["version"], "trajectory": json.dumps(row.get("trajectory")),
            "error": row.get("error"), "attempts": int(row.get("attempts", 1)),
            "finished_at": time.time(),
            **{m: row.get(m) for m in METRICS},
        }
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        with self._db:
            self._db.execute(f"INSERT OR REPLACE INTO episodes ({names}) VALUES ({marks})",
                             tuple(values.values()))

    def frame(self, experiment: str | None = None, include_errors: bool = False
              ) -> pd.DataFrame:
        """The episodes as a DataFrame, the configuration spread into columns."""
        query = "SELECT * FROM episodes"
        clauses, params = [], []
        if experiment is not None:
            clauses.append("experiment = ?")
            params.append(experiment)
        if not include_errors:
            clauses.append("status = 'ok'")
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


def scenario_label(spec: Mapping[str, Any]) -> str:
    """A scenario entry as a label: ``small``, ``small(connectivity=8)``, ``den520d(targets=6)``."""
    base = spec.get("preset") or os.path.splitext(os.path.basename(spec["map"]))[0]
    extra = ",".join(f"{k}={v}" for k, v in sorted(spec.items()) if k not in ("preset", "map"))
    return f"{base}({extra})" if extra else base


def policy_label(spec: Mapping[str, Any]) -> str:
    """A policy entry as a label naming every parameter:
    ``pomcp(exploration=chES,simulations=100)``."""
    params = {k: v for k, v in spec.items() if k != "name"}
    if not params:
        return spec["name"]
    return spec["name"] + "(" + ",".join(f"{k}={v}" for k, v in sorted(params.items())) + ")"
