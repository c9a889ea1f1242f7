"""Driver behind ./run_all.sh: run every scenario's table for a level, then analyse,
draw and report.  Plain Python (no YADE import): jobs are separate YADE processes.

    /usr/bin/python3 -m yade_scripts.driver [--level L | --sweep | --study NAME]
        [--only NAME...] [--out DIR] [-j N] [-t N] [--redraw] [--force] [--dry-run] [--store-study]
        [--scheduler local|slurm [--partition P] [--time HH:MM:SS] [--account A]] [--collect]

Scenarios are the modules of ``silolib/params/`` (nothing here names one).  A level's
runs are the rows of ``yade_scripts/tables/<scenario>.<level>.table`` (a scenario
without that table runs its level defaults once; a scenario without that level is
skipped with a note).  ``--sweep`` runs the speed-against-error tables
``<scenario>.sweep.table`` (each row at its own level; run files under
``OUT/sweep/<scenario>/runs/``; a complete level run with the same state_id and level
is copied instead of rerun).  ``--study NAME`` runs the table
``<scenario>.<NAME>.table`` of every scenario whose analysis declares that study, then
builds the study's summary (``--store-study`` keeps it in ``docs/studies/``).  Every
mode ends with the analyses, the speed-against-error summaries and the report.

Each job is one table row, started exactly as yade-batch starts it
(``YADE_BATCH=table:line yade_noserver -n -x script``), so a table that runs here runs
under yade-batch too.  Rows are validated (parameter names and ranges) before any job
starts.  A run whose HDF5 file is complete is skipped unless --force.  Jobs start
longest first by their measured cost (``docs/costs.json``).  ``--scheduler slurm``
submits the same rows as SLURM job arrays instead (:mod:`yade_scripts.slurm`), and
``--collect`` says what became of them before analysing.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import time

from analysis import costs, io
from yade_scripts.common import vtk
from yade_scripts import slurm
from silolib.params import LEVELS, params_for_level, scenario_levels, scenarios
from silolib.tables import RUN_COLUMNS, level_table, read_sweep_table, read_table, study_table, sweep_table

REPO = io.repo_root()
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")


class Job:
    def __init__(self, scenario, level, table, line, params, out, description=""):
        self.scenario, self.level, self.table, self.line = scenario, level, table, line
        self.params = params
        self.out = out
        self.description = description
        self.path = io.run_path(out, scenario, params.state_id)
        self.log = io.log_path(out, scenario, params.state_id)
        self.proc = None
        self.t_start = self.t_end = None
        self.status = "waiting"
        self.estimate_s, self.estimate_source = None, "not measured"
        self.threads = 1   # YADE threads of the job (--threads)
        # the table as planned: the job reads its row from a copy of this text, so a table
        # edited while the driver runs cannot change which row a later job runs
        self.table_text = None
        if table:
            with open(table) as f:
                self.table_text = f.read()

    @property
    def name(self):
        tag = f" {self.description}" if self.description else ""
        return f"{self.scenario}:{self.params.state_id[:8]}{tag}"


def _row_level(row, default):
    """A row's level: its ``level`` column, else ``default``."""
    return row.get("level") or default


def _jobs_of_table(scenario, table, out, level=None, force=False):
    """Jobs of every row of ``table`` (each at ``level``, or at its own level column)."""
    _, rows, numbers = read_table(table)
    jobs = []
    for row, line in zip(rows, numbers):
        phys = {k: v for k, v in row.items() if not k.startswith("!") and k not in RUN_COLUMNS}
        row_level = _row_level(row, level)
        if row_level is None:
            raise ValueError(f"table {table}:{line}: no level column")
        if level is not None and row_level != level:
            raise ValueError(f"table {table}:{line}: level column {row_level!r} differs from --level {level}")
        try:
            params = params_for_level(scenario, row_level, phys)
        except ValueError as e:
            raise ValueError(f"table {table}:{line}: {e}") from None
        job = Job(scenario, row_level, table, line, params, out, row.get("description", ""))
        if not force and io.is_complete(job.path, scenario):
            job.status = "done (stored)"
        jobs.append(job)
    return jobs


def plan_jobs(names, level, out, force, notes=None):
    """Validate every table row of ``level`` and return the jobs (complete runs marked
    'done').  A scenario without ``level`` is skipped; ``notes`` collects why."""
    jobs = []
    for s in names:
        if level not in scenario_levels(s):
            if notes is not None:
                notes.append(f"{s}: no {level} level defined (its levels: {', '.join(scenario_levels(s))}), skipped")
            continue
        table = level_table(s, level)
        if os.path.exists(table):
            jobs += _jobs_of_table(s, table, out, level, force)
        else:
            job = Job(s, level, None, 0, params_for_level(s, level, {}), out, f"{level} defaults")
            if not force and io.is_complete(job.path, s):
                job.status = "done (stored)"
            jobs.append(job)
    _refuse_duplicates(jobs)
    return jobs


def plan_study_jobs(names, study, out, force):
    """Jobs of the table ``<scenario>.<study>.table`` of every scenario in ``names`` that has one."""
    jobs = []
    for s in names:
        table = study_table(s, study)
        if os.path.exists(table):
            jobs += _jobs_of_table(s, table, out, None, force)
    if not jobs:
        raise ValueError(f"--study: no table yade_scripts/tables/<scenario>.{study}.table for "
                         f"{', '.join(names)}")
    _refuse_duplicates(jobs)
    return jobs


def _refuse_duplicates(jobs):
    ids = [j.path for j in jobs]
    dup = {p for p in ids if ids.count(p) > 1}
    if dup:
        raise ValueError(f"tables: rows with identical parameters (same state_id): {sorted(dup)}")


def plan_sweep_jobs(names, out, force, notes=None):
    """Jobs of every scenario's sweep table, each row at its own level, run files under
    ``OUT/sweep``.  Every row is validated before any job starts; a scenario without a
    sweep table is skipped with a note."""
    jobs = []
    sweep_out = io.sweep_dir(out)
    for s in names:
        table = sweep_table(s)
        if not os.path.exists(table):
            if notes is not None:
                notes.append(f"{s}: no sweep table ({os.path.relpath(table, REPO)}), skipped")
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
    src = io.run_path(out, job.scenario, job.params.state_id)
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


def attach_estimates(jobs, stored=None):
    """Each job's estimated CPU s from the measured costs (:mod:`analysis.costs`)."""
    stored = costs.load_stored() if stored is None else stored
    for j in jobs:
        j.estimate_s, j.estimate_source = costs.estimate(stored, j.scenario, j.level, j.params.state_id)
    return jobs


def start_order(jobs):
    """Jobs sorted longest estimate first (jobs without an estimate first: they may be
    long); table order among equals."""
    return sorted(jobs, key=lambda j: (j.estimate_s is not None, -(j.estimate_s or 0.0)))


def job_command(job):
    """The command of one job: YADE's launcher with ``--threads`` (its ``-j``: OpenMP threads
    of this job; at 1 thread a run is deterministic, at more the contact forces are summed
    in a thread-dependent order)."""
    script = os.path.join(REPO, "yade_scripts", f"{job.scenario}.py")
    return [LAUNCHER, "--threads", str(int(job.threads)), "-n", "-x", script, "--level", job.level,
            "--out", job.out]


def table_snapshot(job) -> str | None:
    """Path of the copy of the job's table as it was planned
    (``OUT/<scenario>/tables/<name>.<sha1 of the text>.table``; written once, atomically;
    the line numbers are those of the planned text).  None for a job without a table."""
    if not job.table:
        return None
    digest = hashlib.sha1(job.table_text.encode()).hexdigest()[:12]
    base = os.path.basename(job.table)
    stem = base[:-len(".table")] if base.endswith(".table") else base
    path = os.path.join(io.scenario_dir(job.out, job.scenario), "tables", f"{stem}.{digest}.table")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with io.atomic_write(path) as tmp:
            with open(tmp, "w") as f:
                f.write(job.table_text)
    return path


def start_job(job, force):
    out = job.out
    os.makedirs(os.path.dirname(job.log), exist_ok=True)
    env = dict(os.environ, SILO_OUT=out, SILO_LEVEL=job.level, SILO_FORCE="1" if force else "0",
               OMP_NUM_THREADS=str(int(job.threads)))
    if job.table:
        env["YADE_BATCH"] = f"{table_snapshot(job)}:{job.line}"
    else:
        env.pop("YADE_BATCH", None)
    logf = open(job.log, "w")
    job.proc = subprocess.Popen(job_command(job), stdout=logf, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env, cwd=REPO)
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


def eta_text(todo, running, durations, n_parallel, now):
    """Overall ETA [s]: each waiting or running job counts its estimate (measured cost of
    its row or scenario, :func:`attach_estimates`) scaled by the measured/estimated ratio
    of its scenario's finished runs; a scenario with no estimate and no finished run is
    named, not guessed.  ``durations``: {scenario: [(wall s, estimate s or None), ...]}."""
    measured = {}
    for s, items in durations.items():
        walls = [w for w, _ in items]
        pairs = [(w, e) for w, e in items if e]
        measured[s] = dict(mean=sum(walls) / len(walls),
                           scale=(sum(w for w, _ in pairs) / sum(e for _, e in pairs)) if pairs else None)

    def expected(j):
        m = measured.get(j.scenario)
        if j.estimate_s:
            return j.estimate_s * (m["scale"] if m and m["scale"] else 1.0)
        return m["mean"] if m else None

    unknown = {}
    left = 0.0
    for j in list(todo) + list(running):
        e = expected(j)
        if e is None:
            unknown[j.scenario] = unknown.get(j.scenario, 0) + 1
            continue
        left += max(e - (now - j.t_start), 0.0) if j in running else e
    if not left and unknown and not measured:
        return "ETA: no measured cost for " + ", ".join(f"{n} {s} run(s)" for s, n in sorted(unknown.items()))
    text = f"ETA ~{left / max(n_parallel, 1):.0f} s"
    if unknown:
        text += " + " + ", ".join(f"{n} {s} run(s) not yet timed" for s, n in sorted(unknown.items()))
    return text


def run_jobs(jobs, n_parallel, force, progress_s=15.0):
    todo = start_order([j for j in jobs if j.status == "waiting"])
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
                durations.setdefault(j.scenario, []).append((j.t_end - j.t_start, j.estimate_s))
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


def dry_run_lines(jobs, n_parallel):
    """What --dry-run prints: every run with its state and estimate, and the totals."""
    lines = [f"{'scenario':<18} {'state_id':<16} {'level':<9} {'status':<24} {'est. CPU s':>10}  description / estimate from"]
    todo_cpu, unknown = [], 0
    for j in jobs:
        est = "—" if j.estimate_s is None else f"{j.estimate_s:.0f}"
        lines.append(f"{j.scenario:<18} {j.params.state_id:<16} {j.level:<9} {j.status:<24} {est:>10}  "
                     f"{j.description or '—'} ({j.estimate_source})")
        if j.status == "waiting":
            if j.estimate_s is None:
                unknown += 1
            else:
                todo_cpu.append(j.estimate_s)
    wall = costs.wall_time(todo_cpu, n_parallel)
    lines.append(f"{sum(1 for j in jobs if j.status == 'waiting')} run(s) to start: {sum(todo_cpu):.0f} CPU s "
                 f"estimated, about {wall:.0f} s ({wall / 60:.1f} min) wall at -j {n_parallel}"
                 + (f"; {unknown} run(s) with no measured cost, not in these totals" if unknown else ""))
    return lines


def analyse(names, out):
    """Every scenario's analysis (summary.json + figures) and speed-against-error summary
    (from the sweep's stored runs, else the stored measured summary); returns failures."""
    from analysis import pipeline, speed_error
    errors = []
    for s in names:
        try:
            if pipeline.analyze_scenario(out, s) is None:
                print(f"[run_all] {s}: no completed run stored, no summary", flush=True)
        except Exception as e:  # report and go on with the others
            errors.append(f"{s}: {type(e).__name__}: {e}")
            print(f"[run_all] analysis of {s} failed: {type(e).__name__}: {e}", flush=True)
        if not os.path.exists(sweep_table(s)):
            continue
        try:
            res, origin = pipeline.speed_against_error(out, s)
            if origin == "runs":
                print(f"[run_all] {s}: speed against error from {res['n_rows_run']} of {len(res['rows'])} "
                      f"sweep rows; front: {', '.join(res['front'])}", flush=True)
            elif origin == "stored":
                print(f"[run_all] {s}: no sweep runs here; speed against error from the stored measured "
                      f"summary {speed_error.STORED_DIR}/{s}.json", flush=True)
        except Exception as e:
            errors.append(f"{s} speed against error: {type(e).__name__}: {e}")
            print(f"[run_all] speed against error of {s} failed: {type(e).__name__}: {e}", flush=True)
    return errors


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", REPO, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="run_all.sh", description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--level", default=None, choices=LEVELS, help="resolution level (default quick)")
    mode.add_argument("--sweep", action="store_true",
                      help="run the speed-against-error tables <scenario>.sweep.table (rows carry their own level)")
    mode.add_argument("--study", default=None, metavar="NAME",
                      help="run the study tables <scenario>.NAME.table and build the study's summary")
    ap.add_argument("--only", nargs="+", metavar="NAME", default=None)
    ap.add_argument("--out", default=os.path.join(REPO, "results"))
    ap.add_argument("-j", type=int, default=2, dest="jobs")
    ap.add_argument("-t", "--threads", type=int, default=1, metavar="N",
                    help="YADE threads per job (its --threads / -j; default 1: deterministic runs)")
    ap.add_argument("--redraw", action="store_true", help="figures and report from stored files only")
    ap.add_argument("--force", action="store_true", help="rerun runs whose file is complete")
    ap.add_argument("--dry-run", action="store_true", help="list the runs and their estimated cost; run nothing")
    ap.add_argument("--store-study", action="store_true",
                    help="with --study: keep the study's summary in docs/studies/ (measured copy for the report)")
    ap.add_argument("--store-reference", action="store_true",
                    help="with --level reference: keep each scenario's reference summary in docs/studies/ "
                         "(shown beside the quick numbers in every later report)")
    ap.add_argument("--vtk", action="store_true",
                    help="ParaView snapshots of every run (OUT/<scenario>/vtk/<state_id>/<state_id>.pvd): at every "
                         "phase end and every --vtk-period-s of simulated time (docs/VTK.md)")
    ap.add_argument("--vtk-period-s", type=float, default=None, metavar="S",
                    help=f"with --vtk: simulated time between two snapshots [s] (default {vtk.DEFAULT_PERIOD_S})")
    slurm.add_arguments(ap)   # last: it adds --threads only if no option above defines it
    a = ap.parse_args(argv)
    out = os.path.abspath(a.out)
    if a.jobs < 1:
        ap.error("-j: must be >= 1")
    if a.threads < 1:
        ap.error(f"--threads: must be >= 1, got {a.threads}")
    if a.sweep and a.redraw:
        ap.error("--sweep: not with --redraw (--redraw already redraws the sweeps from stored runs)")
    if a.dry_run and a.redraw:
        ap.error("--dry-run: not with --redraw (--redraw runs nothing already)")
    if a.store_study and not a.study:
        ap.error("--store-study: only with --study NAME")
    if a.store_reference and a.level != "reference":
        ap.error("--store-reference: only with --level reference")
    # ParaView snapshots: a run setting handed to the jobs in their environment (no state_id change)
    if a.vtk_period_s is not None and not a.vtk:
        ap.error("--vtk-period-s: only with --vtk")
    if a.vtk and a.redraw:
        ap.error("--vtk: not with --redraw (--redraw runs nothing)")
    if a.vtk:
        try:
            period = vtk.parse_period(vtk.DEFAULT_PERIOD_S if a.vtk_period_s is None else a.vtk_period_s,
                                      "--vtk-period-s")
        except ValueError as e:
            ap.error(str(e))
        os.environ[vtk.ENV_PERIOD] = repr(period)   # the jobs inherit it
    else:
        os.environ.pop(vtk.ENV_PERIOD, None)        # off unless asked, whatever the shell exported
    try:
        slurm.check_options(a)
    except slurm.SlurmError as e:
        ap.error(str(e))
    a.redraw = a.redraw or a.collect
    a.level = a.level or "quick"
    known = scenarios()
    if a.only:
        bad = [s for s in a.only if s not in known]
        if bad:
            ap.error(f"--only: unknown scenario(s) {bad}; known: {known}")
        names = a.only
    else:
        names = known
    if a.study:
        from analysis import scenario as api
        with_study = [s for s in names
                      if a.study in getattr(api.analysis_module(s), "STUDIES", {})]
        if not with_study:
            ap.error(f"--study: no scenario of {names} declares a study {a.study!r}")
        names = with_study
    if a.collect and not slurm.submissions(out):
        print(f"error: --collect: no SLURM submission under {slurm.slurm_dir(out)} "
              f"(submit first: ./run_all.sh --scheduler slurm --out {out})", file=sys.stderr)
        return 2
    if not a.dry_run:
        try:
            os.makedirs(out, exist_ok=True)
            probe = io.atomic_path(os.path.join(out, ".write_test"))
            os.unlink(probe)
        except OSError as e:
            print(f"error: --out: output folder {out} is not writable ({e.strerror})", file=sys.stderr)
            return 2
    t0 = time.time()
    failed = []
    n_open = None
    if a.redraw:
        try:
            n_open = slurm.collect(out, required=a.collect)
        except slurm.SlurmError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    if not a.redraw:
        notes = []
        try:
            if a.sweep:
                jobs = plan_sweep_jobs(names, out, a.force, notes)
            elif a.study:
                jobs = plan_study_jobs(names, a.study, out, a.force)
            else:
                jobs = plan_jobs(names, a.level, out, a.force, notes)
            attach_estimates(jobs)
            if a.vtk and not a.dry_run:   # every snapshot folder, before any job starts (nothing written)
                for j in jobs:
                    vtk.check_folder_creatable(vtk.snapshot_dir(j.out, j.scenario, j.params.state_id))
                n_stored = sum(j.status != "waiting" for j in jobs)
                if n_stored:
                    notes.append(f"--vtk: {n_stored} run(s) already complete are not rerun and get no "
                                 f"snapshots (--force reruns them)")
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        for n in notes:
            print(f"[run_all] {n}", flush=True)
        what = "sweep tables" if a.sweep else (f"study {a.study}" if a.study else f"level {a.level}")
        if a.scheduler == "slurm":
            try:
                return slurm.submit(jobs, out, slurm.options_of(a), dry_run=a.dry_run)
            except slurm.SlurmError as e:
                print(f"error: {e}", file=sys.stderr)
                return 2
        if a.dry_run:
            print(f"[run_all] dry run, {what}: nothing is started", flush=True)
            print("\n".join(dry_run_lines(jobs, a.jobs)), flush=True)
            return 0
        todo = [j.estimate_s for j in jobs if j.status == "waiting" and j.estimate_s is not None]
        print(f"[run_all] {what}: {len(jobs)} runs in {', '.join(sorted({j.scenario for j in jobs})) or '—'}; "
              f"{sum(j.status.startswith('done') for j in jobs)} already complete; -j {a.jobs}; estimated "
              f"{sum(todo):.0f} CPU s, ~{costs.wall_time(todo, a.jobs):.0f} s wall from measured costs",
              flush=True)
        if a.jobs * a.threads > (os.cpu_count() or 1):
            print(f"[run_all] note: -j {a.jobs} x --threads {a.threads} = {a.jobs * a.threads} threads on "
                  f"{os.cpu_count()} cores", flush=True)
        for j in jobs:
            j.threads = a.threads
        failed = run_jobs(jobs, a.jobs, a.force)
    errors = []
    if a.study:
        from analysis import pipeline
        for s in names:
            try:
                data = pipeline.build_study(out, s, a.study)
                print(f"[run_all] {s}: study {a.study} from {len(data.get('runs', []))} run(s) -> "
                      f"{io.study_path(out, s, a.study)}", flush=True)
                if a.store_study:
                    path = pipeline.store_study(out, s, a.study, time.strftime("%Y-%m-%d"), _commit())
                    print(f"[run_all] {s}: study {a.study} stored in {os.path.relpath(path, REPO)}", flush=True)
            except (ValueError, io.RunFileError) as e:
                errors.append(f"{s} study {a.study}: {e}")
                print(f"error: study {a.study} of {s}: {e}", file=sys.stderr)
    errors += analyse(names, out)
    if a.store_reference:
        from analysis import pipeline
        for s in names:
            try:
                path = pipeline.store_reference(out, s, time.strftime("%Y-%m-%d"), _commit())
                print(f"[run_all] {s}: reference summary stored in {os.path.relpath(path, REPO)}", flush=True)
            except ValueError as e:
                errors.append(f"{s} --store-reference: {e}")
                print(f"error: --store-reference: {e}", file=sys.stderr)
    from analysis import report
    try:
        paths = report.build_report(out, names)
        print(f"[run_all] report: {', '.join(paths)}", flush=True)
    except (ValueError, io.RunFileError) as e:
        errors.append(f"report: {e}")
        print(f"error: report: {e}", file=sys.stderr)
    print(f"[run_all] finished in {time.time() - t0:.0f} s wall; {len(failed)} failed runs, "
          f"{len(errors)} analysis errors", flush=True)
    return 1 if (failed or errors or (a.collect and n_open)) else 0


if __name__ == "__main__":
    sys.exit(main())
