"""Runs of the checkpoint tests and of benchmarks/checkpoint_resume.py: one smoke row per
contact law, a run killed with SIGKILL after chosen checkpoints and rerun, an
uninterrupted run that reloads its own checkpoints at given steps, and the comparison of
two run files (bit for bit, or by their headlines).  Plain Python: YADE runs as
``yade_scripts/yade_noserver`` processes."""
from __future__ import annotations

import glob
import importlib
import math
import os
import signal
import subprocess
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")

#: one smoke row per contact law in use (the scenario's smoke table rows)
CASES = {
    "linear_vibrating": dict(scenario="vibrating_silo", law="linear (ViscEl), vibrating walls, poured batches",
                             sets=["frequency_Hz=20", "amplitude_m=0.0015", "orifice_diameter_m=0.055"]),
    "linear_2d": dict(scenario="silo_bottoms_2d", law="linear (ViscEl), 2D discs, arch watch",
                      sets=["bottom=flat"]),
    "capillary_pea": dict(scenario="pea_silo", law="capillary (ViscElCap liquid bridges)",
                          sets=["cohesion_over_cmax=0.25", "seed=1"]),
    "clumps_soybean": dict(scenario="soybean_silo", law="Hertz-Mindlin with 4-sphere clumps, adaptive step",
                           sets=["tube=False"]),
}

#: attributes that are costs or bookkeeping of the run, not its physics: not compared
COST_ATTRS = {"cpu_time_s", "wall_time_s", "particle_steps_per_s", "engine_time_s", "python_hook_time_fraction",
              "load_average_start", "load_average_end", "checkpoints", "resumes", "checkpoint_period_s",
              "checkpoint_period_used_s",
              "host_cores"}


def command(case: str, out, extra=()) -> list:
    c = CASES[case]
    cmd = ["nice", "-n", "10", LAUNCHER, "-n", "-x", os.path.join(REPO, "yade_scripts", f"{c['scenario']}.py"),
           "--level", "smoke", "--out", str(out)]
    for s in c["sets"]:
        cmd += ["--set", s]
    return cmd + list(extra)


def run_row(case: str, out, *, period_s=0.0, reload_at=(), extra=(), timeout=1200, env=None):
    """One complete run of the case's row; ``reload_at``: steps at which the run writes a
    checkpoint and continues from it in the same process (SILO_CHECKPOINT_RELOAD_AT)."""
    e = dict(os.environ if env is None else env, SILO_CHECKPOINT_S=str(period_s))
    if reload_at:
        e["SILO_CHECKPOINT_RELOAD_AT"] = ",".join(str(int(i)) for i in reload_at)
    else:
        e.pop("SILO_CHECKPOINT_RELOAD_AT", None)
    return subprocess.run(command(case, out, extra), env=e, capture_output=True, text=True, timeout=timeout,
                          cwd=REPO)


def checkpoints(out, case: str, kind="inside", phase=None) -> list:
    sc = CASES[case]["scenario"]
    found = sorted(glob.glob(os.path.join(str(out), sc, "checkpoints", "*", f"*-{kind}-*")))
    return [p for p in found if not p.endswith(".refused") and (phase is None or p.endswith("-" + phase))]


def kill_after(case: str, out, *, period_s: float, n: int, phase=None, timeout=900) -> str:
    """Start the row and kill it with SIGKILL as soon as ``n`` new checkpoints written
    inside a phase (inside ``phase`` if given) exist; returns the newest checkpoint of
    any kind on disk after the kill (the one a rerun resumes from)."""
    seen = set(checkpoints(out, case))
    env = dict(os.environ, SILO_CHECKPOINT_S=str(period_s))
    env.pop("SILO_CHECKPOINT_RELOAD_AT", None)
    os.makedirs(str(out), exist_ok=True)
    log_path = os.path.join(str(out), f"{case}.killed.log")
    log = open(log_path, "a")
    proc = subprocess.Popen(command(case, out), env=env, stdout=subprocess.DEVNULL, stderr=log, cwd=REPO)
    t0 = time.time()
    try:
        while True:
            new = [p for p in checkpoints(out, case, phase=phase) if p not in seen]
            if len(new) >= n:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                every = checkpoints(out, case) + checkpoints(out, case, kind="end")
                return max(every, key=lambda p: os.path.basename(p)[:6])
            if proc.poll() is not None:
                log.flush()
                raise RuntimeError(f"{case}: the run ended (exit {proc.returncode}) before {n} checkpoints"
                                   f"{' in ' + phase if phase else ''}: {open(log_path).read()[-2000:]}")
            if time.time() - t0 > timeout:
                raise RuntimeError(f"{case}: no {n} checkpoints after {timeout} s")
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()


def record(out, case: str):
    from analysis import io
    sc = CASES[case]["scenario"]
    files = glob.glob(os.path.join(str(out), sc, "runs", "*.h5"))
    if len(files) != 1:
        raise AssertionError(f"{case}: expected one run file in {out}, found {files}")
    return io.read_run(files[0], scenario=sc)


def _array(x):
    return np.asarray(x.data if hasattr(x, "data") else x)


def differences(a, b) -> list:
    """Everything two run files differ in, bit for bit: every time series and field, every
    attribute but costs and bookkeeping (:data:`COST_ATTRS`)."""
    out = []
    for group in ("time_series", "fields"):
        A, B = getattr(a, group), getattr(b, group)
        for k in sorted(set(A) ^ set(B)):
            out.append(f"{group}/{k}: only in one file")
        for k in sorted(set(A) & set(B)):
            x, y = _array(A[k]), _array(B[k])
            if x.shape != y.shape or not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                out.append(f"{group}/{k}: differs (shapes {x.shape}, {y.shape})")
    for k in sorted((set(a.attrs) | set(b.attrs)) - COST_ATTRS):
        if repr(a.attrs.get(k)) != repr(b.attrs.get(k)):
            out.append(f"attribute {k}: {str(a.attrs.get(k))[:60]} vs {str(b.attrs.get(k))[:60]}")
    return out


def prefix_differences(a, b, t_end: float) -> list:
    """Time series samples before ``t_end`` [s] that differ between two run files."""
    ta, tb = _array(a.time_series["time"]), _array(b.time_series["time"])
    na, nb = int(np.sum(ta < t_end)), int(np.sum(tb < t_end))
    if na != nb or na == 0:
        return [f"{na} and {nb} samples before t = {t_end} s"]
    out = []
    for k in sorted(set(a.time_series) & set(b.time_series)):
        x, y = _array(a.time_series[k])[:na], _array(b.time_series[k])[:na]
        if not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
            out.append(f"time_series/{k} differs before t = {t_end} s")
    return out


def headlines(rec, scenario: str) -> dict:
    """``{key: value}`` of the scenario's HEADLINES for one run (its analyze_run)."""
    mod = importlib.import_module(f"analysis.{scenario}")
    row = mod.analyze_run(rec)
    return {h.key: _number(row.get(h.key)) for h in mod.HEADLINES}


def run_numbers(rec, scenario: str) -> dict:
    """The scenario's headlines and the numbers every discharge run has (defined even
    where a smoke run leaves a headline undefined): discharged mass [kg] and count, the
    discharge phase's duration [s] and mean rate [kg/s], and the last recorded number of
    liquid bridges where they are recorded."""
    out = headlines(rec, scenario)
    masses = _array(rec.fields["exit_mass"]) if "exit_mass" in rec.fields else np.zeros(0)
    last = rec.attrs["phases"][-1]
    duration = float(last["t_end_s"] - last["t_start_s"])
    out.update(discharged_mass_kg=float(masses.sum()), discharged_count=float(masses.size),
               discharge_duration_s=duration,
               mean_discharge_rate_kg_s=float(masses.sum()) / duration if duration > 0 else None)
    if "liquid_bridges" in rec.time_series:
        out["liquid_bridges_at_end"] = float(_array(rec.time_series["liquid_bridges"])[-1])
    return out


def _number(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def tick_steps(n_steps: int, fractions, hook_period: int = 50) -> list:
    """Steps just after a run-loop tick (multiples of the hook period, + 1), at the given
    fractions of a run of ``n_steps``: where a checkpoint can be written."""
    return [hook_period * max(1, int(f * n_steps / hook_period)) + 1 for f in fractions]
