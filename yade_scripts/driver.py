"""Driver behind ./run_all.sh: run every scenario's table for a level, then analyse,
draw and report.  Plain Python (no YADE import): jobs are separate YADE processes.

    /usr/bin/python3 -m yade_scripts.driver [--level L | --sweep] [--only NAME...] [--out DIR]
                                            [-j N] [--redraw] [--force]

``--sweep`` runs the speed-against-error tables ``<scenario>.sweep.table`` instead of
a level's tables: every row carries its own ``level`` and ``sweep_role``; the run
files go to ``OUT/sweep/<scenario>/runs/`` (apart from the level runs, whose folder
``OUT/<scenario>/runs/`` the analyses read), and a complete level run with the same
state_id and level is copied instead of rerun.  Every mode ends with the analyses,
the speed-against-error summaries (``OUT/<scenario>/speed_error.json``) and the report.

Each job is one table row, started exactly as yade-batch starts it
(``YADE_BATCH=table:line yade_noserver -n -x script``), so a table that runs here runs
under yade-batch too.  Rows are validated (parameter names and ranges) before any
job starts.  A run whose HDF5 file is complete is skipped unless --force.
"""
from __future__ import annotations

import argparse
import importlib
import os
import shutil
import subprocess
import sys
import time

from analysis import io
from silolib.params import SCENARIOS, available_scenarios, params_for_level
from silolib.tables import RUN_COLUMNS, read_sweep_table, read_table

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")
TABLES = os.path.join(REPO, "yade_scripts", "tables")
SWEEP_DIR = "sweep"   # OUT/sweep/<scenario>/runs/: the sweep's run files (the runner writes OUT/<scenario>/runs/)
# Jobs start scenario by scenario in this order: the scenarios' quick runs from the longest to the
# shortest (measured CPU s per run: soybean ~1 900-2 150, vibrating 85-310, 2D ~220, pea 16-275), so
# the long runs start first and pea's many short runs fill both cores to the end.  Table order within
# a scenario; a scenario not listed starts last.
START_ORDER = ("soybean_silo", "vibrating_silo", "silo_bottoms_2d", "pea_silo")


class Job:
    def __init__(self, scenario, level, table, line, params, out, description=""):
        self.scenario, self.level, self.table, self.line = scenario, level, table, line
        self.params = params
        self.out = out
        self.description = description
        self.path = os.path.join(out, scenario, "runs", f"{params.state_id}.h5")
        self.log = os.path.join(out, scenario, "logs", f"{params.state_id}.log")
        self.proc = None
        self.t_start = self.t_end = None
        self.status = "waiting"

    @property
    def name(self):
        tag = f" {self.description}" if self.description else ""
        return f"{self.scenario}:{self.params.state_id[:8]}{tag}"


def plan_jobs(scenarios, level, out, force):
    """Validate every table row and return the jobs (complete runs marked 'done')."""
    jobs = []
    for s in scenarios:
        table = os.path.join(REPO, "yade_scripts", "tables", f"{s}.{level}.table")
        if os.path.exists(table):
            _, rows, numbers = read_table(table)
        else:
            table, rows, numbers = None, [{}], [0]
        for row, line in zip(rows, numbers):
            phys = {k: v for k, v in row.items() if not k.startswith("!") and k not in RUN_COLUMNS}
            if row.get("level", level) != level:
                raise ValueError(f"table {table}:{line}: level column {row['level']!r} differs from --level {level}")
            try:
                params = params_for_level(s, level, phys)
            except ValueError as e:
                where = f"table {table}:{line}" if table else s
                raise ValueError(f"{where}: {e}") from None
            job = Job(s, level, table, line, params, out)
            if not force and io.is_complete(job.path, s):
                job.status = "done (stored)"
            jobs.append(job)
    _refuse_duplicates(jobs)
    return jobs


def _refuse_duplicates(jobs):
    ids = [j.path for j in jobs]
    dup = {p for p in ids if ids.count(p) > 1}
    if dup:
        raise ValueError(f"tables: rows with identical parameters (same state_id): {sorted(dup)}")


def sweep_table(scenario):
    return os.path.join(TABLES, f"{scenario}.sweep.table")


def plan_sweep_jobs(scenarios, out, force):
    """Jobs of every scenario's sweep table (``<scenario>.sweep.table``), each row at its
    own level, run files under ``OUT/sweep``.  Every row is validated before any job
    starts; a scenario without a sweep table is skipped with a note."""
    jobs = []
    sweep_out = os.path.join(out, SWEEP_DIR)
    for s in scenarios:
        table = sweep_table(s)
        if not os.path.exists(table):
            print(f"[run_all] {s}: no sweep table ({os.path.relpath(table, REPO)}), skipped", flush=True)
            continue
        for row in read_sweep_table(table):
            try:
                params = params_for_level(s, row["level"], row["params"])
            except ValueError as e:
                raise ValueError(f"table {table}:{row['line']}: {e}") from None
            job = Job(s, row["level"], table, row["line"], params, sweep_out, row["description"])
            if not force and io.is_complete(job.path, s):
                job.status = "done (stored)"
            elif not force and reuse_level_run(job, out):
                job.status = "done (copied level run)"
            jobs.append(job)
    _refuse_duplicates(jobs)
    return jobs


def reuse_level_run(job, out) -> bool:
    """Copy a complete level run of the same physics (state_id) and level from
    ``OUT/<scenario>/runs/`` to the sweep's run folder; True if done."""
    src = os.path.join(out, job.scenario, "runs", os.path.basename(job.path))
    try:
        rec = io.read_run(src, scenario=job.scenario)
    except io.RunFileError:
        return False
    if rec.settings.get("level") != job.level:
        return False
    os.makedirs(os.path.dirname(job.path), exist_ok=True)
    with io.atomic_write(job.path) as tmp:
        shutil.copyfile(src, tmp)
    return True


def start_job(job, force):
    out = job.out
    os.makedirs(os.path.dirname(job.log), exist_ok=True)
    env = dict(os.environ, SILO_OUT=out, SILO_LEVEL=job.level, SILO_FORCE="1" if force else "0",
               OMP_NUM_THREADS="1")
    if job.table:
        env["YADE_BATCH"] = f"{job.table}:{job.line}"
    else:
        env.pop("YADE_BATCH", None)
    script = os.path.join(REPO, "yade_scripts", f"{job.scenario}.py")
    logf = open(job.log, "w")
    job.proc = subprocess.Popen([LAUNCHER, "-n", "-x", script, "--level", job.level, "--out", out],
                                stdout=logf, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=env, cwd=REPO)
    job._logf = logf
    job.t_start = time.time()
    job.status = "running"


def _last_progress(job):
    try:
        with open(job.log, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 600))
            lines = f.read().decode(errors="replace").strip().splitlines()
        return lines[-1][-110:] if lines else ""
    except OSError:
        return ""


def start_rank(job):
    """Position of ``job``'s scenario in :data:`START_ORDER` (unlisted scenarios last)."""
    return START_ORDER.index(job.scenario) if job.scenario in START_ORDER else len(START_ORDER)


def eta_text(todo, running, durations, n_parallel, now):
    """Overall ETA [s] from the measured wall time of the finished runs, scenario by scenario:
    a waiting or running job is estimated by the mean duration of its own scenario's finished
    runs (the scenarios' runs differ by 10-100x); jobs of a scenario with no finished run yet
    are counted and named, not guessed.  ``durations``: {scenario: [wall s, ...]}."""
    mean = {s: sum(d) / len(d) for s, d in durations.items() if d}
    if not mean:
        return "ETA: after the first run finishes"
    unknown = {}
    for j in list(todo) + list(running):
        if j.scenario not in mean:
            unknown[j.scenario] = unknown.get(j.scenario, 0) + 1
    left = sum(mean[j.scenario] for j in todo if j.scenario in mean) + \
        sum(max(mean[j.scenario] - (now - j.t_start), 0.0) for j in running if j.scenario in mean)
    text = f"ETA ~{left / max(n_parallel, 1):.0f} s"
    if unknown:
        text += " + " + ", ".join(f"{n} {s} run(s) not yet timed" for s, n in sorted(unknown.items()))
    means = ", ".join(f"{s} {m:.0f} s" for s, m in sorted(mean.items()))
    return f"{text} (mean wall per finished run: {means})"


def run_jobs(jobs, n_parallel, force, progress_s=15.0):
    todo = sorted((j for j in jobs if j.status == "waiting"), key=start_rank)   # stable: table order kept
    running, failed = [], []
    durations = {}
    last = 0.0
    while todo or running:
        while todo and len(running) < n_parallel:
            j = todo.pop(0)
            start_job(j, force)
            running.append(j)
        for j in list(running):
            rc = j.proc.poll()
            if rc is None:
                continue
            j._logf.close()
            j.t_end = time.time()
            running.remove(j)
            if rc == 0 and io.is_complete(j.path, j.scenario):
                j.status = "done"
                durations.setdefault(j.scenario, []).append(j.t_end - j.t_start)
            else:
                j.status = f"FAILED (exit {rc})"
                failed.append(j)
                print(f"[run_all] {j.name} FAILED (exit {rc}); log {j.log}:\n    "
                      + _last_progress(j), flush=True)
        now = time.time()
        if now - last >= progress_s or not (todo or running):
            last = now
            n_done = sum(1 for j in jobs if j.status.startswith("done"))
            eta_s = eta_text(todo, running, durations, n_parallel, now)
            print(f"[run_all] done {n_done}/{len(jobs)}, running {len(running)}, waiting {len(todo)}, "
                  f"failed {len(failed)}; {eta_s}", flush=True)
            for j in running:
                print(f"    {j.name} {now - j.t_start:.0f} s: {_last_progress(j)}", flush=True)
        time.sleep(0.5)
    return failed


def analyse(scenarios, out, skip_without_runs=False):
    """Run each scenario's analysis (summary.json + figures) and its speed-against-error
    summary (from the sweep's stored runs, if any); returns failures.  With
    ``skip_without_runs`` a scenario with no stored level run is skipped, not a failure
    (``--sweep`` alone makes no level runs; ``--redraw`` draws what is stored)."""
    from analysis import speed_error
    from analysis.figures import common as common_figures
    from analysis.figures import fractional as fractional_figures
    errors = []
    try:   # the fractional oscillator's solution family (seed 000, Fig. 3 shapes)
        frac_dir = os.path.join(out, "fractional")
        os.makedirs(frac_dir, exist_ok=True)
        fractional_figures.draw_solution_family(frac_dir)
    except Exception as e:
        errors.append(f"fractional: {type(e).__name__}: {e}")
    for s in scenarios:
        try:
            if skip_without_runs and not common_figures.completed_runs(out, s):
                print(f"[run_all] {s}: no stored level run, level analysis skipped", flush=True)
            else:
                common_figures.draw_discharge_overview(out, s)
                mod_name = f"analysis.{s}"
                if importlib.util.find_spec(mod_name) is not None:
                    importlib.import_module(mod_name).analyze(out)
        except Exception as e:  # report and go on with the others
            errors.append(f"{s}: {type(e).__name__}: {e}")
            print(f"[run_all] analysis of {s} failed: {type(e).__name__}: {e}", flush=True)
        table = sweep_table(s)
        if not os.path.exists(table):
            continue
        try:
            res = speed_error.analyze(out, s, table, os.path.join(out, SWEEP_DIR))
            if res is not None:
                print(f"[run_all] {s}: speed against error from {res['n_rows_run']} of {len(res['rows'])} "
                      f"sweep rows; front: {', '.join(res['front'])}", flush=True)
            elif speed_error.from_stored(out, s) is not None:
                print(f"[run_all] {s}: no sweep runs here; speed against error from the stored measured "
                      f"summary {speed_error.STORED_DIR}/{s}.json", flush=True)
        except Exception as e:
            errors.append(f"{s} speed against error: {type(e).__name__}: {e}")
            print(f"[run_all] speed against error of {s} failed: {type(e).__name__}: {e}", flush=True)
    return errors


def main(argv=None):
    ap = argparse.ArgumentParser(prog="run_all.sh", description=__doc__.split("\n\n")[0])
    ap.add_argument("--level", default=None, choices=("smoke", "quick", "full"),
                    help="resolution level (default quick)")
    ap.add_argument("--sweep", action="store_true",
                    help="run the speed-against-error tables <scenario>.sweep.table (rows carry their own level)")
    ap.add_argument("--only", nargs="+", metavar="NAME", default=None)
    ap.add_argument("--out", default=os.path.join(REPO, "results"))
    ap.add_argument("-j", type=int, default=2, dest="jobs")
    ap.add_argument("--redraw", action="store_true", help="figures and report from stored files only")
    ap.add_argument("--force", action="store_true", help="rerun runs whose file is complete")
    a = ap.parse_args(argv)
    out = os.path.abspath(a.out)
    if a.jobs < 1:
        ap.error("-j: must be >= 1")
    if a.sweep and a.level:
        ap.error("--level: not with --sweep (each sweep row has its own level column)")
    if a.sweep and a.redraw:
        ap.error("--sweep: not with --redraw (--redraw already redraws the sweeps from stored runs)")
    a.level = a.level or "quick"
    known = available_scenarios()
    if a.only:
        bad = [s for s in a.only if s not in SCENARIOS]
        if bad:
            ap.error(f"--only: unknown scenario(s) {bad}; known: {sorted(SCENARIOS)}")
        missing = [s for s in a.only if s not in known]
        if missing:
            ap.error(f"--only: scenario(s) {missing} not implemented in this checkout; available: {known}")
        scenarios = a.only
    else:
        scenarios = known
    try:
        os.makedirs(out, exist_ok=True)
        probe = io.atomic_path(os.path.join(out, ".write_test"))
        os.unlink(probe)
    except OSError as e:
        print(f"error: --out: output folder {out} is not writable ({e.strerror})", file=sys.stderr)
        return 2
    t0 = time.time()
    failed = []
    if not a.redraw:
        try:
            jobs = (plan_sweep_jobs(scenarios, out, a.force) if a.sweep
                    else plan_jobs(scenarios, a.level, out, a.force))
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        what = "sweep tables" if a.sweep else f"level {a.level}"
        print(f"[run_all] {what}: {len(jobs)} runs in {', '.join(sorted({j.scenario for j in jobs})) or '—'}; "
              f"{sum(j.status.startswith('done') for j in jobs)} already complete; -j {a.jobs}", flush=True)
        failed = run_jobs(jobs, a.jobs, a.force)
    errors = analyse(scenarios, out, skip_without_runs=a.sweep or a.redraw)
    from analysis import report
    try:
        paths = report.build_report(out, scenarios)
        print(f"[run_all] report: {', '.join(paths)}", flush=True)
    except (ValueError, io.RunFileError) as e:
        errors.append(f"report: {e}")
        print(f"error: report: {e}", file=sys.stderr)
    print(f"[run_all] finished in {time.time() - t0:.0f} s wall; {len(failed)} failed runs, "
          f"{len(errors)} analysis errors", flush=True)
    return 1 if (failed or errors) else 0


if __name__ == "__main__":
    sys.exit(main())
