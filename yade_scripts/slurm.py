"""SLURM back end of ``./run_all.sh``: each table as one job array, and what became of it.

    ./run_all.sh --scheduler slurm [--level L | --sweep | --study NAME] [--partition P]
                 [--time HH:MM:SS] [--threads N] [--account A] --out SHARED_DIR
    ./run_all.sh --collect --out SHARED_DIR

Submitting plans the rows exactly as a local run does (:mod:`yade_scripts.driver`: every
row validated, complete rows skipped), prints each row's estimated CPU-hours from the
measured costs (:mod:`analysis.costs`), and submits every table (one scenario's
``<scenario>.<level>.table``, sweep or study table) as one ``sbatch --array``.  Array task
*i* runs row *i* of that submission through ``yade_scripts/yade_noserver`` with
``YADE_BATCH=table:line``, as a local job does, into the same ``--out`` folder, which
must be on a filesystem every node sees (so must the checkout).  Nothing is asked
interactively.

A task whose time limit comes near gets SIGUSR1 (``--signal=B:USR1@LEAD``) in its batch
shell; the shell stops the run (SIGTERM) and requeues the task (``scontrol requeue``,
the array is submitted ``--requeue``), which reruns the same row: a run resumes from its
checkpoint where the runner keeps one, else it starts again.  A row requeues at most
:data:`MAX_REQUEUES` times.  Slurm holds a requeued task about two minutes before it may
start again.

Layout under ``OUT/slurm/`` (one folder per submitted array)::

    <stamp>_<scenario>.<table kind>_<random>/
        table           the table as submitted (rows are read from this copy)
        rows.json       array index -> scenario, level, line, state_id, run file, run log
        job.sh          the batch script given to sbatch
        submitted.json  job id, sbatch command, options (written once sbatch accepted it)
        logs/<job>_<index>.log     SLURM's output of each task (appended across requeues)
        status/<index>.status      one line per event of each task: start, exit, requeued, ...
    status.json         the last collect: every submitted row with its state

The YADE output of each run goes to ``OUT/<scenario>/logs/<state_id>.log`` as in a local
run (appended, one header line per attempt).

``--collect`` (and ``--redraw`` when submissions exist) reads those records, asks
``squeue`` which tasks are still queued, and says for every row whether it is complete,
pending, running, failed (with its job id, why, and the log paths) or missing (never
started, or its log is not visible here); then the driver analyses and reports.
"""
from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import time

from analysis import io

REPO = io.repo_root()
LAUNCHER = os.path.join(REPO, "yade_scripts", "yade_noserver")
SLURM_FOLDER = "slurm"

#: a row is requeued at most this many times (a run longer than its time limit that
#: cannot resume would otherwise requeue for ever); 10 lets a 7-CPU-day row finish under
#: 24 h limits at one thread once runs resume from checkpoints
MAX_REQUEUES = 10
#: [s] how long before its time limit a task is told to stop (SIGUSR1); Slurm checks time
#: limits every ~30-60 s, so the signal comes up to a minute earlier than asked
WARNING_LEAD_S = 120
#: filesystems that every node of a cluster can mount (checked by the type of --out's mount)
NETWORK_FS = ("nfs", "nfs4", "lustre", "gpfs", "beegfs", "cephfs", "ceph", "cifs", "smb3", "smbfs",
              "glusterfs", "fuse.glusterfs", "fuse.sshfs", "panfs", "wekafs", "pvfs2", "orangefs",
              "afs", "fuse.cephfs", "fuse.beegfs", "fuse.lustre", "9p", "virtiofs")
#: filesystems that live in one machine's memory: never seen by another node
MEMORY_FS = ("tmpfs", "ramfs", "devtmpfs")
#: squeue states of a task that is running (every other listed state is waiting)
RUNNING_STATES = ("RUNNING", "COMPLETING", "CONFIGURING", "SIGNALING", "SUSPENDED", "STOPPED")


class SlurmError(ValueError):
    """Bad input or a refusal by SLURM: one ``error:`` line, nothing submitted."""


# ---- options --------------------------------------------------------------------------

def add_arguments(ap):
    """The SLURM options of ``run_all.sh`` (``--threads`` only when the driver has none)."""
    ap.add_argument("--scheduler", default="local", choices=("local", "slurm"),
                    help="local: run the jobs on this machine (default); slurm: submit each table as one "
                         "sbatch job array into the shared --out folder")
    ap.add_argument("--partition", default=None, metavar="P", help="with --scheduler slurm: sbatch --partition")
    ap.add_argument("--time", default=None, metavar="HH:MM:SS",
                    help="with --scheduler slurm: time limit of each task (HH:MM:SS or D-HH:MM:SS; "
                         "default: the partition's)")
    ap.add_argument("--account", default=None, metavar="A", help="with --scheduler slurm: sbatch --account")
    ap.add_argument("--collect", action="store_true",
                    help="after --scheduler slurm: say which rows are complete, queued, failed or missing "
                         "(job ids, logs), then analyse and report (as --redraw)")
    if "--threads" not in ap._option_string_actions:
        # the local runner's own --threads option may come with the driver; until then the
        # SLURM back end takes it (YADE's -j and --cpus-per-task of every task)
        ap.add_argument("--threads", type=int, default=None, metavar="N",
                        help="with --scheduler slurm: YADE threads (-j) and CPUs of every task (default 1)")
        ap.set_defaults(_slurm_threads_option=True)


def parse_time_limit(text: str) -> int:
    """Seconds of a ``--time`` value ``HH:MM:SS`` or ``D-HH:MM:SS`` (ValueError naming it)."""
    m = re.fullmatch(r"(?:(\d+)-)?(\d+):([0-5]\d):([0-5]\d)", str(text).strip())
    if not m:
        raise SlurmError(f"--time: {text!r} is not HH:MM:SS or D-HH:MM:SS (e.g. 12:00:00, 2-00:00:00)")
    days, h, mi, s = (int(g) if g else 0 for g in m.groups())
    total = ((days * 24 + h) * 60 + mi) * 60 + s
    if total <= 0:
        raise SlurmError(f"--time: {text!r} is zero; give the time limit of one task")
    return total


def warning_lead(limit_s: int | None) -> int:
    """[s] lead of the stop signal before the time limit: :data:`WARNING_LEAD_S`, or a
    quarter of a short limit."""
    if limit_s is None:
        return WARNING_LEAD_S
    return max(1, min(WARNING_LEAD_S, limit_s // 4))


def check_options(a):
    """Cross-checks of the SLURM options (SlurmError naming the option)."""
    slurm_only = [f"--{n}" for n in ("partition", "time", "account") if getattr(a, n) is not None]
    if a.scheduler != "slurm":
        if slurm_only:
            raise SlurmError(f"{slurm_only[0]}: only with --scheduler slurm")
        if getattr(a, "_slurm_threads_option", False) and a.threads is not None:
            raise SlurmError("--threads: only with --scheduler slurm")
    if a.collect:
        if a.scheduler == "slurm":
            raise SlurmError("--collect: not with --scheduler slurm (collect after the arrays ran: "
                             "./run_all.sh --collect --out DIR)")
        for flag in ("sweep", "dry_run", "force"):
            if getattr(a, flag, False):
                raise SlurmError(f"--collect: not with --{flag.replace('_', '-')} (it runs nothing)")
    threads = getattr(a, "threads", None)
    if threads is not None and threads <= 0:
        raise SlurmError(f"--threads: must be >= 1, got {threads}")
    if a.time is not None:
        parse_time_limit(a.time)
    for name in ("partition", "account"):
        v = getattr(a, name)
        if v is not None and not re.fullmatch(r"[A-Za-z0-9_.,+-]+", v):
            raise SlurmError(f"--{name}: {v!r} is not a SLURM {name} name")
    if a.scheduler == "slurm" and not a.dry_run:
        find_sbatch()


def options_of(a) -> dict:
    """The submission options of parsed ``run_all.sh`` arguments."""
    return dict(threads=getattr(a, "threads", None) or 1, time=a.time, partition=a.partition,
                account=a.account, force=bool(a.force))


# ---- the cluster --------------------------------------------------------------------

def find_sbatch() -> str:
    path = shutil.which("sbatch")
    if path is None:
        raise SlurmError("--scheduler slurm: no sbatch on PATH (run on the cluster's login node, "
                         "or install Debian's slurm-client)")
    return path


def _tool(name: str, sbatch: str) -> str:
    """A SLURM client beside ``sbatch`` (same installation), else from PATH."""
    beside = os.path.join(os.path.dirname(sbatch), name)
    return beside if os.access(beside, os.X_OK) else (shutil.which(name) or name)


def _run(cmd, timeout=60):
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError) as e:
        return subprocess.CompletedProcess(cmd, 127, "", f"{cmd[0]}: {e}")


def filesystem_type(path: str, mountinfo: str = "/proc/self/mountinfo") -> tuple[str, str]:
    """(type, mount point) of the filesystem holding ``path`` (the longest mount point
    that contains it in ``mountinfo``); ("unknown", "") when it cannot be read."""
    real = os.path.realpath(path)
    best, fstype = "", "unknown"
    try:
        with open(mountinfo) as f:
            for line in f:
                left, _, right = line.partition(" - ")
                mnt = left.split()[4].replace("\\040", " ")
                inside = real == mnt or real.startswith(mnt.rstrip("/") + "/")
                if inside and len(mnt) >= len(best):
                    best, fstype = mnt, right.split()[0]
    except OSError:
        pass
    return fstype, best


def cluster_hosts(sbatch: str, partition: str | None) -> list[str] | None:
    """Host names of the nodes of ``partition`` (the default one when None), or None
    when sinfo cannot tell."""
    cmd = [_tool("sinfo", sbatch), "-h", "-N", "-o", "%n"]
    if partition:
        cmd += ["-p", partition]
    res = _run(cmd)
    if res.returncode != 0:
        return None
    hosts = sorted({h.strip() for h in res.stdout.split() if h.strip()})
    return hosts or None


def shared_check(paths, hosts, fstype_of=filesystem_type) -> list[str]:
    """Warnings about folders the nodes may not see; SlurmError for one they cannot see.

    ``hosts``: the nodes' host names (None: unknown).  A single-node cluster on this
    machine sees every folder; a network filesystem is seen by every node that mounts it;
    a memory filesystem (tmpfs) is never seen by another node; anything else cannot be
    checked from here (each task checks at its start)."""
    this = socket.gethostname().split(".")[0]
    if hosts and all(h.split(".")[0] == this for h in hosts):
        return []
    warnings = []
    for what, path in paths:
        fstype, mnt = fstype_of(path)
        if fstype in NETWORK_FS:
            continue
        if fstype in MEMORY_FS and hosts:
            raise SlurmError(f"{what}: {path} is on {fstype} ({mnt}), the memory of this machine: the nodes "
                             f"{', '.join(hosts[:4])}{' ...' if len(hosts) > 4 else ''} cannot see it; "
                             f"give a folder on the cluster's shared filesystem")
        warnings.append(f"{what}: {path} is on {fstype} ({mnt or '?'}); cannot check from here that every node "
                        f"sees it (each task checks at its start and fails with a message if not)")
    return warnings


# ---- planning -----------------------------------------------------------------------

class ArrayPlan:
    """One sbatch array: the waiting rows of one table (or a level's defaults)."""

    def __init__(self, scenario, table, out, jobs):
        self.scenario, self.table, self.out, self.jobs = scenario, table, out, jobs

    @property
    def kind(self) -> str:
        """The table's name without scenario and extension (``smoke``, ``sweep``, ...)."""
        if not self.table:
            return f"{self.jobs[0].level}_defaults"
        base = os.path.basename(self.table)
        return base[len(self.scenario) + 1:-len(".table")] if base.endswith(".table") else base


def group_arrays(jobs) -> list[ArrayPlan]:
    """The waiting jobs grouped by table (first-seen order); one array each."""
    groups = {}
    for j in jobs:
        if j.status != "waiting":
            continue
        groups.setdefault((j.scenario, j.table, j.out), []).append(j)
    return [ArrayPlan(s, t, o, js) for (s, t, o), js in groups.items()]


def cost_lines(jobs, threads: int, limit_s: int | None) -> list[str]:
    """Estimated CPU-hours of every row to submit (from the measured costs), the total,
    and a note for each row whose estimate is longer than the time limit."""
    lines = [f"    {'scenario':<18} {'state_id':<16} {'description':<22} {'est. CPU-h':>10}  from"]
    total, unknown, over = 0.0, 0, []
    for j in jobs:
        if j.estimate_s is None:
            unknown += 1
            est = "—"
        else:
            total += j.estimate_s
            est = f"{j.estimate_s / 3600:.3g}"
            if limit_s is not None and j.estimate_s / threads > limit_s:
                over.append(j)
        lines.append(f"    {j.scenario:<18} {j.params.state_id:<16} {(j.description or '—')[:22]:<22} "
                     f"{est:>10}  {j.estimate_source}")
    lines.append(f"    total {total / 3600:.3g} CPU-h for {len(jobs)} row(s)"
                 + (f", {unknown} not measured (not in the total)" if unknown else "")
                 + f"; {threads} thread(s) per task")
    for j in over:
        lines.append(f"    note: {j.scenario} {j.params.state_id} needs ~{j.estimate_s / threads / 3600:.3g} h "
                     f"at {threads} thread(s), more than --time: it is stopped at the limit and requeued "
                     f"(at most {MAX_REQUEUES} times); it gets further only if runs resume from checkpoints")
    return lines


# ---- the batch script ---------------------------------------------------------------

def _q(s) -> str:
    return shlex.quote(str(s))


def job_script(plan: ArrayPlan, sub_dir: str, table_copy: str | None, options: dict, repo: str = REPO) -> str:
    """The batch script of one array (bash; every path absolute, every value quoted).
    ``repo``: the checkout whose ``yade_scripts/`` the tasks run (tests give another)."""
    threads = options["threads"]
    limit_s = parse_time_limit(options["time"]) if options.get("time") else None
    head = ["#!/bin/bash",
            f"#SBATCH --job-name={_q('silo_' + plan.scenario + '_' + plan.kind)}",
            f"#SBATCH --array=0-{len(plan.jobs) - 1}",
            "#SBATCH --ntasks=1",
            f"#SBATCH --cpus-per-task={threads}",
            f"#SBATCH --output={_q(os.path.join(sub_dir, 'logs', '%A_%a.log'))}",
            "#SBATCH --open-mode=append",
            "#SBATCH --requeue",
            f"#SBATCH --signal=B:USR1@{warning_lead(limit_s)}",
            f"#SBATCH --chdir={_q(repo)}"]
    if options.get("time"):
        head.append(f"#SBATCH --time={options['time']}")
    if options.get("partition"):
        head.append(f"#SBATCH --partition={options['partition']}")
    if options.get("account"):
        head.append(f"#SBATCH --account={options['account']}")
    cases = []
    for i, j in enumerate(plan.jobs):
        row = f"{table_copy}:{j.line}" if table_copy else ""
        cases.append(f"  {i}) LEVEL={_q(j.level)} ROW={_q(row)} STATE_ID={_q(j.params.state_id)} "
                     f"RUN_OUT={_q(j.out)} RUN_LOG={_q(j.log)} DESCRIPTION={_q(j.description or '-')} ;;")
    body = f"""
# Written by ./run_all.sh --scheduler slurm ({time.strftime('%Y-%m-%d %H:%M:%S')}): array task i
# runs row i of {_q(os.path.join(sub_dir, 'rows.json'))}, as a local job does.
set -u
SUB={_q(sub_dir)}
REPO={_q(repo)}
SCENARIO={_q(plan.scenario)}
THREADS={threads}
MAX_REQUEUES={MAX_REQUEUES}
task=${{SLURM_ARRAY_TASK_ID:?not started as an array task of sbatch}}
case "$task" in
{chr(10).join(cases)}
  *) echo "error: array index $task: this submission has {len(plan.jobs)} rows" >&2; exit 2 ;;
esac
jobtag="${{SLURM_ARRAY_JOB_ID}}_$task"
attempt=$(( ${{SLURM_RESTART_COUNT:-0}} + 1 ))
host=$(hostname)
event() {{ echo "$(date -Is) job=$jobtag attempt=$attempt host=$host $*" >> "$SUB/status/$task.status"; }}
say() {{ echo "[slurm $jobtag] $*"; }}

# the node must see the submission folder (shared filesystem) and have Debian's YADE
if [ ! -f "$SUB/rows.json" ] || [ ! -x "$REPO/yade_scripts/yade_noserver" ]; then
  say "error: --out folder $SUB or checkout $REPO not visible on $host: not on a shared filesystem"
  exit 2
fi
mkdir -p "$SUB/status"
if [ ! -x /usr/bin/yade-double ]; then
  say "error: no Debian YADE on $host (/usr/bin/yade-double); every node needs the package yade"
  event "exit rc=2 reason=no-yade"
  exit 2
fi

say "$SCENARIO $STATE_ID ($DESCRIPTION), attempt $attempt on $host, $(date -Is)"
event "start"
near_limit=0
requeued=0
child=
on_warning() {{ near_limit=1; say "time limit near: stopping the run to requeue it"; [ -n "$child" ] && kill -TERM "$child" 2>/dev/null; }}
on_term() {{
  if [ "$requeued" = 1 ]; then exit 0; fi
  say "SIGTERM (scancel or the time limit): stopping the run"
  [ -n "$child" ] && kill -TERM "$child" 2>/dev/null
  event "terminated signal=TERM"
  exit 143
}}
trap on_warning USR1
trap on_term TERM

mkdir -p "$(dirname "$RUN_LOG")"
echo "=== slurm job $jobtag attempt $attempt on $host $(date -Is)" >> "$RUN_LOG"
if [ -n "$ROW" ]; then export YADE_BATCH="$ROW"; else unset YADE_BATCH; fi
export SILO_OUT="$RUN_OUT" SILO_LEVEL="$LEVEL" SILO_FORCE={1 if options.get("force") else 0} OMP_NUM_THREADS="$THREADS"
"$REPO/yade_scripts/yade_noserver" -j "$THREADS" -n -x "$REPO/yade_scripts/$SCENARIO.py" \\
    --level "$LEVEL" --out "$RUN_OUT" >> "$RUN_LOG" 2>&1 < /dev/null &
child=$!
# a trapped signal ends 'wait' early: wait again until the run has ended
while kill -0 "$child" 2>/dev/null; do wait "$child"; done
wait "$child"; rc=$?
child=

if [ "$rc" = 0 ]; then
  say "run ended (exit 0); run log $RUN_LOG"
  event "exit rc=0"
  exit 0
fi
if [ "$near_limit" = 1 ]; then
  if [ "$attempt" -gt "$MAX_REQUEUES" ]; then
    say "time limit: not requeued again ($MAX_REQUEUES requeues used)"
    event "exit rc=$rc reason=time-limit-requeues-used"
    exit 1
  fi
  event "requeued reason=time-limit-near"
  requeued=1
  if ! out=$(scontrol requeue "$jobtag" 2>&1); then
    requeued=0
    say "error: scontrol requeue $jobtag failed: $out"
    event "exit rc=$rc reason=requeue-failed"
    exit 1
  fi
  say "requeued (the same row reruns)"
  # SLURM now ends this attempt; do not report an exit of our own before it does
  for _ in $(seq 60); do sleep 1; done
  exit 0
fi
say "run failed (exit $rc); run log $RUN_LOG"
event "exit rc=$rc"
exit "$rc"
"""
    return "\n".join(head) + "\n" + body


# ---- submitting ---------------------------------------------------------------------

def slurm_dir(out_root: str) -> str:
    return os.path.join(out_root, SLURM_FOLDER)


def _write_text(path: str, text: str, mode: int = 0o644) -> str:
    with io.atomic_write(path) as tmp:
        with open(tmp, "w") as f:
            f.write(text)
        os.chmod(tmp, mode)
    return path


def _row_record(j, out_root, index):
    rel = os.path.relpath
    return dict(index=index, scenario=j.scenario, level=j.level, line=j.line, state_id=j.params.state_id,
                description=j.description or "", table=j.table and rel(j.table, REPO),
                run_file=rel(j.path, out_root), run_log=rel(j.log, out_root))


def _sbatch_error_option(message: str, options: dict) -> str:
    """The option that sbatch's refusal names, with its value (for the error line)."""
    low = message.lower()
    for name in ("partition", "account"):
        if name in low and options.get(name):
            return f"--{name} {options[name]}"
    if ("time limit" in low or "--time" in low) and options.get("time"):
        return f"--time {options['time']}"
    return "sbatch"


def submit(jobs, out_root: str, options: dict, dry_run: bool = False) -> int:
    """Submit the waiting ``jobs`` (driver Jobs with estimates) as one array per table.

    ``options``: threads, time, partition, account.  Every check is made and every array
    is accepted by ``sbatch --test-only`` before the first is submitted; if a later real
    submission fails, the arrays submitted before it are cancelled (by job id) and their
    folders removed.  Returns the exit status (0 submitted, 2 refused)."""
    limit_s = parse_time_limit(options["time"]) if options.get("time") else None
    threads = options["threads"]
    if dry_run and shutil.which("sbatch") is None:
        sbatch, hosts, queued = None, None, {}    # a plan can be costed away from the cluster
    else:
        sbatch = find_sbatch()
        hosts = cluster_hosts(sbatch, options.get("partition"))
        queued = queued_rows(out_root, sbatch)
    warnings = shared_check([("--out", out_root), ("checkout", REPO)], hosts)
    for j in jobs:
        if j.status == "waiting" and (j.scenario, j.params.state_id) in queued:
            j.status = f"queued ({queued[(j.scenario, j.params.state_id)]})"
    arrays = group_arrays(jobs)
    waiting = [j for a in arrays for j in a.jobs]
    for w in warnings:
        print(f"[slurm] warning: {w}", flush=True)
    n_done = sum(j.status.startswith("done") for j in jobs)
    n_queued = sum(j.status.startswith("queued") for j in jobs)
    print(f"[slurm] {len(jobs)} rows: {n_done} complete, {n_queued} already queued, {len(waiting)} to submit "
          f"as {len(arrays)} job array(s); estimated CPU-hours per row from the measured costs:", flush=True)
    if waiting:
        print("\n".join(cost_lines(waiting, threads, limit_s)), flush=True)
    for j in jobs:
        if j.status.startswith("queued"):
            print(f"[slurm] {j.scenario} {j.params.state_id}: {j.status}, not submitted again", flush=True)
    if dry_run or not arrays:
        print("[slurm] " + ("dry run: nothing submitted" if dry_run else "nothing to submit"), flush=True)
        return 0
    base = slurm_dir(out_root)
    made, submitted = [], []
    try:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        os.makedirs(base, exist_ok=True)
        prepared = []
        for a in arrays:
            sub = tempfile.mkdtemp(prefix=f"{stamp}_{a.scenario}.{a.kind}_", dir=base)
            made.append(sub)
            os.chmod(sub, 0o755)
            for d in ("logs", "status"):
                os.makedirs(os.path.join(sub, d))
            table_copy = None
            if a.table:
                table_copy = os.path.join(sub, "table")
                with io.atomic_write(table_copy) as tmp:
                    # the table as the driver planned it (its jobs hold the text), not as it is now
                    text = getattr(a.jobs[0], "table_text", None)
                    if text is None:
                        shutil.copyfile(a.table, tmp)
                    else:
                        with open(tmp, "w") as f:
                            f.write(text)
            rows = [_row_record(j, out_root, i) for i, j in enumerate(a.jobs)]
            io.write_json(os.path.join(sub, "rows.json"), dict(scenario=a.scenario, kind=a.kind, rows=rows))
            script = _write_text(os.path.join(sub, "job.sh"), job_script(a, sub, table_copy, options), 0o755)
            prepared.append((a, sub, script))
        for a, sub, script in prepared:          # every array must pass before any is submitted
            res = _run([sbatch, "--test-only", script])
            if res.returncode != 0:
                msg = " ".join(res.stderr.split()) or f"exit {res.returncode}"
                raise SlurmError(f"{_sbatch_error_option(msg, options)}: SLURM refused the job: {msg}")
        for a, sub, script in prepared:
            cmd = [sbatch, "--parsable", script]
            res = _run(cmd)
            job_id = res.stdout.strip().split(";")[0]
            if res.returncode != 0 or not job_id.isdigit():
                msg = " ".join(res.stderr.split()) or f"exit {res.returncode}"
                raise SlurmError(f"{_sbatch_error_option(msg, options)}: SLURM refused the job: {msg}")
            submitted.append(job_id)
            io.write_json(os.path.join(sub, "submitted.json"),
                          dict(job_id=job_id, submitted_at=time.time(),
                               submitted=time.strftime("%Y-%m-%dT%H:%M:%S%z"), command=cmd,
                               options=options, n_rows=len(a.jobs), out=out_root))
            print(f"[slurm] {a.scenario} {a.kind}: job {job_id}, array 0-{len(a.jobs) - 1} ({len(a.jobs)} row(s)); "
                  f"SLURM logs {os.path.join(sub, 'logs', job_id + '_<index>.log')}", flush=True)
    except (SlurmError, OSError) as e:
        if submitted:
            _run([_tool("scancel", sbatch)] + submitted)
        for sub in made:
            shutil.rmtree(sub, ignore_errors=True)
        msg = str(e) if isinstance(e, SlurmError) else f"--out: cannot write the submission under {base}: {e}"
        if submitted:
            msg += f" (arrays {', '.join(submitted)} submitted before it were cancelled)"
        raise SlurmError(msg) from None
    print(f"[slurm] {len(waiting)} row(s) submitted in {len(submitted)} array(s); when they are done: "
          f"./run_all.sh --collect --out {out_root}", flush=True)
    return 0


# ---- collecting ---------------------------------------------------------------------

def submissions(out_root: str) -> list[dict]:
    """Every accepted submission under ``OUT/slurm`` (oldest first): its folder, job id,
    time and rows."""
    base = slurm_dir(out_root)
    subs = []
    if not os.path.isdir(base):
        return subs
    for name in sorted(os.listdir(base)):
        folder = os.path.join(base, name)
        try:
            with open(os.path.join(folder, "submitted.json")) as f:
                sub = json.load(f)
            with open(os.path.join(folder, "rows.json")) as f:
                rows = json.load(f)["rows"]
        except (OSError, ValueError, KeyError, TypeError):
            continue  # not a submission folder, or one that SLURM never accepted
        subs.append(dict(folder=folder, job_id=str(sub["job_id"]), at=float(sub.get("submitted_at", 0)),
                         rows=rows))
    subs.sort(key=lambda s: s["at"])
    return subs


def squeue_tasks(job_ids, sbatch: str | None):
    """{(job id, index): state} of the queued tasks of ``job_ids``; None when squeue
    cannot be asked."""
    if not job_ids:
        return {}
    squeue = _tool("squeue", sbatch) if sbatch else shutil.which("squeue")
    if not squeue:
        return None
    res = _run([squeue, "-h", "-r", "-j", ",".join(job_ids), "-o", "%F|%K|%T"])
    if res.returncode != 0:
        if "invalid job id" in res.stderr.lower():
            return {}  # SLURM has forgotten every one of them: none is queued
        return None
    tasks = {}
    for line in res.stdout.splitlines():
        parts = line.strip().split("|")
        if len(parts) == 3 and parts[1].isdigit():
            tasks[(parts[0], int(parts[1]))] = parts[2]
    return tasks


def queued_rows(out_root: str, sbatch: str) -> dict:
    """{(scenario, state_id): 'job J_i PENDING'} of submitted rows still in the queue."""
    subs = submissions(out_root)
    tasks = squeue_tasks([s["job_id"] for s in subs], sbatch)
    if tasks is None:
        print("[slurm] warning: squeue did not answer: rows of earlier submissions that are still queued "
              "cannot be told apart and are submitted again", flush=True)
        tasks = {}
    found = {}
    for s in subs:
        for r in s["rows"]:
            state = tasks.get((s["job_id"], r["index"]))
            if state:
                found[(r["scenario"], r["state_id"])] = f"job {s['job_id']}_{r['index']} {state}"
    return found


def _last_event(path: str) -> dict:
    try:
        with open(path) as f:
            lines = [l for l in f.read().splitlines() if l.strip()]
    except OSError:
        return {}
    if not lines:
        return {}
    words = lines[-1].split()
    ev = dict(w.split("=", 1) for w in words[1:] if "=" in w)
    ev["when"], ev["event"] = words[0], next((w for w in words[1:] if "=" not in w), "")
    ev["n_events"] = len(lines)
    return ev


def _slurm_reason(log: str) -> str:
    """SLURM's own last word in a task log (``*** JOB ... CANCELLED AT ... ***``)."""
    try:
        with open(log, errors="replace") as f:
            hits = [l.strip() for l in f if "***" in l and "JOB" in l]
    except OSError:
        return ""
    if not hits:
        return ""
    m = re.search(r"\*\*\*\s*(.*?)\s*\*\*\*", hits[-1])
    return m.group(1) if m else hits[-1]


def row_states(out_root: str, sbatch: str | None = None) -> tuple[list[dict], bool]:
    """The state of every submitted row (its latest submission) and whether squeue answered.

    state: complete | running | pending | failed | missing."""
    subs = submissions(out_root)
    latest = {}
    for s in subs:
        for r in s["rows"]:
            latest[(r["scenario"], r["state_id"])] = (s, r)
    tasks = squeue_tasks(sorted({s["job_id"] for s, _ in latest.values()}), sbatch)
    states = []
    for (scenario, state_id), (s, r) in latest.items():
        job = f"{s['job_id']}_{r['index']}"
        slurm_log = os.path.join(s["folder"], "logs", f"{job}.log")
        run_file = os.path.join(out_root, r["run_file"])
        run_log = os.path.join(out_root, r["run_log"])
        entry = dict(scenario=scenario, state_id=state_id, description=r.get("description", ""),
                     level=r.get("level"), job=job, slurm_log=slurm_log, run_log=run_log, run_file=run_file)
        queued = tasks.get((s["job_id"], r["index"])) if tasks else None
        ev = _last_event(os.path.join(s["folder"], "status", f"{r['index']}.status"))
        if io.is_complete(run_file, scenario):
            entry.update(state="complete", detail="")
        elif queued:
            entry.update(state="running" if queued in RUNNING_STATES else "pending", detail=queued)
        elif ev or os.path.exists(slurm_log):
            why = _slurm_reason(slurm_log)
            if ev.get("event") == "exit":
                detail = f"exit {ev.get('rc', '?')}" + (f" ({ev['reason']})" if ev.get("reason") else "")
            elif ev.get("event") == "terminated":
                detail = "terminated by SIGTERM (scancel or the time limit)"
            elif ev.get("event") == "requeued":
                detail = "requeued, but no longer queued"
            elif ev.get("event") == "start":
                detail = "ended without a word (killed hard: SIGKILL, node failure, out of memory?)"
            else:
                detail = "no status line (the task did not start its run)"
            if tasks is None:
                detail += "; squeue not available here: it may still be queued"
            entry.update(state="failed", detail=detail + (f"; SLURM: {why}" if why else ""),
                         attempt=ev.get("attempt"), host=ev.get("host"))
        else:
            entry.update(state="missing" if tasks is not None else "missing or queued",
                         detail="never started, or its log is not visible here (is --out on the shared "
                                "filesystem?)" if tasks is not None else "squeue not available here")
        states.append(entry)
    return states, tasks is not None


def status_lines(states) -> list[str]:
    counts = {}
    for e in states:
        counts[e["state"]] = counts.get(e["state"], 0) + 1
    order = ("complete", "running", "pending", "failed", "missing", "missing or queued")
    lines = [f"[slurm] {len(states)} submitted row(s): "
             + ", ".join(f"{counts[k]} {k}" for k in order if k in counts)]
    for e in states:
        if e["state"] == "complete":
            continue
        what = f"{e['scenario']} {e['state_id']}" + (f" ({e['description']})" if e["description"] else "")
        lines.append(f"[slurm] {e['state'].upper()} {what}: job {e['job']}"
                     + (f", {e['detail']}" if e["detail"] else "")
                     + f"\n          SLURM log {e['slurm_log']}\n          run log   {e['run_log']}")
    n_queued = sum(e["state"] in ("running", "pending") for e in states)
    if n_queued:
        lines.append(f"[slurm] {n_queued} row(s) still queued: collect again when the arrays are done")
    if any(e["state"] in ("failed", "missing") for e in states):
        lines.append("[slurm] submit again to rerun only the rows that are not complete: "
                     "./run_all.sh --scheduler slurm (same level/table options) --out OUT")
    return lines


def collect(out_root: str, required: bool = True) -> int | None:
    """Print the state of every submitted row and write ``OUT/slurm/status.json``.

    Returns the number of rows not complete; None when there is no submission (an error
    when ``required``)."""
    subs = submissions(out_root)
    if not subs:
        if required:
            raise SlurmError(f"--collect: no SLURM submission under {slurm_dir(out_root)} "
                             f"(submit first: ./run_all.sh --scheduler slurm --out {out_root})")
        return None
    sbatch = shutil.which("sbatch")
    states, asked = row_states(out_root, sbatch)
    print("\n".join(status_lines(states)), flush=True)
    if not asked:
        print("[slurm] note: squeue could not be asked here; states come from the files only", flush=True)
    try:
        io.write_json(os.path.join(slurm_dir(out_root), "status.json"),
                      dict(scenario="slurm_status", written=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                           squeue_asked=asked, rows=states))
    except OSError as e:
        print(f"[slurm] warning: cannot write {slurm_dir(out_root)}/status.json: {e.strerror}", file=sys.stderr)
    return sum(e["state"] != "complete" for e in states)
