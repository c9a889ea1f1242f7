"""What a run costs: measured CPU seconds per run, kept so that a level can be costed
before it starts (``./run_all.sh --dry-run``), its jobs started longest first, and its
ETA given from the first second.

Stored measured costs live in ``docs/costs.json``::

    {"runs": {"<scenario>": {"<state_id>": {"level", "cpu_time_s", "particle_steps",
                                             "n_threads", "measured_on", "commit"}}}}

written by :func:`store` from the complete run files of a results folder.  An
estimate for a row is, in this order: the stored cost of the same state_id; the mean
stored cost of the scenario's runs at the same level; None (unknown: named, never
guessed).
"""
from __future__ import annotations

import datetime
import os

from analysis import io

STORED_NAME = "costs.json"


def stored_path() -> str:
    return os.path.join(io.repo_root(), "docs", STORED_NAME)


def load_stored(path: str | None = None) -> dict:
    """The stored costs ({} when the file does not exist); ValueError naming a bad file."""
    path = path or stored_path()
    if not os.path.exists(path):
        return {}
    data = io.read_summary_json(path, "costs", ("runs",))
    runs = data["runs"]
    if not isinstance(runs, dict):
        raise ValueError(f"{path}: 'runs' must map scenario -> state_id -> cost")
    for s, by_id in runs.items():
        for sid, c in by_id.items():
            if not isinstance(c, dict) or "cpu_time_s" not in c or "level" not in c:
                raise ValueError(f"{path}: runs[{s}][{sid}] lacks cpu_time_s or level")
    return runs


def run_cost(run) -> dict:
    """The cost entry of one run record."""
    a = run.attrs
    return dict(level=run.settings.get("level", "?"), cpu_time_s=float(a.get("cpu_time_s", 0.0)),
                particle_steps=float(a.get("particle_steps", 0.0)), n_threads=int(a.get("n_threads", 1)),
                commit=run.versions.get("git_commit", "unknown"))


def estimate(stored: dict, scenario: str, level: str, state_id: str):
    """(CPU s, where it comes from) for one row; (None, "not measured") when unknown."""
    by_id = stored.get(scenario, {})
    if state_id in by_id and by_id[state_id].get("level") == level:
        entry = by_id[state_id]
        return float(entry["cpu_time_s"]), entry.get("note") or f"measured {entry.get('measured_on', '')}".strip()
    same = [float(c["cpu_time_s"]) for c in by_id.values() if c.get("level") == level]
    if same:
        return sum(same) / len(same), f"mean of {len(same)} measured {scenario} {level} run(s)"
    return None, "not measured"


def wall_time(cpu_seconds, n_parallel: int) -> float:
    """Wall time [s] of running jobs of the given CPU times on ``n_parallel`` cores,
    longest first, each job on the core that frees first (the driver's order)."""
    if n_parallel < 1:
        raise ValueError(f"n_parallel: must be >= 1, got {n_parallel}")
    cores = [0.0] * n_parallel
    for c in sorted((float(x) for x in cpu_seconds), reverse=True):
        k = cores.index(min(cores))
        cores[k] += c
    return max(cores) if cores else 0.0


def store(out_root: str, scenarios, path: str | None = None) -> str:
    """Add the costs of every complete run of ``scenarios`` under ``out_root`` to the
    stored costs (an entry of the same state_id and level is replaced)."""
    path = path or stored_path()
    data = load_stored(path)
    today = datetime.date.today().isoformat()
    for s in scenarios:
        for r in io.completed_runs(out_root, s):
            entry = run_cost(r)
            entry["measured_on"] = today
            data.setdefault(s, {})[r.state_id] = entry
    return io.write_json(path, dict(scenario="costs", runs=data,
                                    note="CPU s of complete runs, written by analysis.costs.store; "
                                         "the driver's estimates before a run"))
