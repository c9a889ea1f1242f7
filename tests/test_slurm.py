"""The SLURM back end (yade_scripts/slurm.py, ./run_all.sh --scheduler slurm / --collect).

Without a cluster: option checks through the driver, the time-limit parser, the
shared-filesystem check, the batch script (its syntax, and its behaviour on a stop
signal, SIGTERM, a failed run and the requeue bound, run by bash with fake SLURM
commands), the submission's roll-back when sbatch refuses, and the row states that
--collect reports.

With a cluster (``test_slurm_cluster_*``): a real single-node SLURM (munged, slurmctld,
slurmd; tests/slurm_cluster.py) in private namespaces of this machine.  Every smoke
table is submitted as an array, one task is cancelled mid-run with scancel and one is
sent the time-limit warning (SIGUSR1) and requeues; --collect names the cancelled row
with its job id and logs; submitting again runs only that row; the finished folder has
the run files a local run writes (by state_id, complete, the vibrating ones bitwise
equal to a local run) and the report.  These need root and take ~4 min on 2 cores; they
are skipped where no cluster can start, and with ``SILO_SLURM_TEST=0`` (docs/CLUSTER.md).
"""
import glob
import json
import os
import signal
import socket
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "tests"))

from analysis import io  # noqa: E402
from yade_scripts import slurm  # noqa: E402

PY = "/usr/bin/python3"


def driver(args, env=None, timeout=300):
    return subprocess.run([PY, "-m", "yade_scripts.driver", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout, env=env or os.environ.copy())


def error_lines(res):
    return [l for l in (res.stdout + res.stderr).splitlines() if "error:" in l]


# ---- options -------------------------------------------------------------------------

@pytest.mark.parametrize("text,seconds", [("00:01:00", 60), ("12:00:00", 43200), ("100:00:00", 360000),
                                          ("2-00:00:00", 172800), ("1-01:02:03", 90123)])
def test_time_limit_parses_hours_and_days(text, seconds):
    assert slurm.parse_time_limit(text) == seconds


@pytest.mark.parametrize("text", ["1:2", "00:60:00", "00:00:60", "abc", "", "1-2", "00:00:00", "-1:00:00",
                                  "1:00", "12:00:00x"])
def test_malformed_time_limit_is_named(text):
    with pytest.raises(slurm.SlurmError, match=r"--time: "):
        slurm.parse_time_limit(text)


def test_warning_lead_fits_inside_short_limits():
    assert slurm.warning_lead(None) == slurm.WARNING_LEAD_S
    assert slurm.warning_lead(3600) == slurm.WARNING_LEAD_S
    assert slurm.warning_lead(60) == 15           # a quarter of a one-minute limit
    assert 0 < slurm.warning_lead(2) < 2


@pytest.mark.parametrize("args,named", [
    (["--scheduler", "pbs"], "pbs"),
    (["--scheduler", "slurm", "--threads", "0"], "--threads"),
    (["--scheduler", "slurm", "--threads", "-2"], "--threads"),
    (["--scheduler", "slurm", "--time", "1:2"], "'1:2'"),
    (["--scheduler", "slurm", "--time", "00:00:00"], "--time"),
    (["--partition", "debug"], "--partition"),
    (["--time", "01:00:00"], "--time"),
    (["--scheduler", "slurm", "--partition", "a b"], "--partition"),
    (["--scheduler", "slurm", "--collect"], "--collect"),
    (["--collect", "--force"], "--collect"),
])
def test_bad_options_give_one_error_line_and_write_nothing(tmp_path, args, named):
    out = tmp_path / "out"
    res = driver([*args, "--level", "smoke", "--out", str(out)])
    assert res.returncode == 2, res.stdout + res.stderr
    errs = error_lines(res)
    assert len(errs) == 1 and named in errs[0], res.stderr
    assert not out.exists()


def test_no_sbatch_on_path_is_an_error_and_nothing_is_submitted(tmp_path):
    out = tmp_path / "out"
    empty = tmp_path / "bin"
    empty.mkdir()
    res = driver(["--scheduler", "slurm", "--level", "smoke", "--out", str(out)],
                 env=dict(os.environ, PATH=str(empty)))
    assert res.returncode == 2
    errs = error_lines(res)
    assert len(errs) == 1 and "no sbatch on PATH" in errs[0]
    assert not out.exists()


def test_collect_without_a_submission_is_an_error(tmp_path):
    res = driver(["--collect", "--out", str(tmp_path / "none")])
    assert res.returncode == 2
    errs = error_lines(res)
    assert len(errs) == 1 and "no SLURM submission" in errs[0]
    assert not (tmp_path / "none").exists()


def test_dry_run_costs_every_row_without_a_cluster(tmp_path):
    empty = tmp_path / "bin"
    empty.mkdir()
    res = driver(["--scheduler", "slurm", "--level", "smoke", "--dry-run", "--time", "00:10:00",
                  "--out", str(tmp_path / "out")], env=dict(os.environ, PATH=str(empty)))
    assert res.returncode == 0, res.stderr
    from yade_scripts.driver import plan_jobs
    from silolib.params import scenarios
    jobs = plan_jobs(scenarios(), "smoke", str(tmp_path / "plan"), False)
    for j in jobs:      # one line per row with its estimated CPU-hours
        line = next(l for l in res.stdout.splitlines() if j.params.state_id in l)
        assert j.scenario in line
    assert "CPU-h" in res.stdout and "dry run: nothing submitted" in res.stdout
    assert not (tmp_path / "out").exists()


# ---- shared filesystem ----------------------------------------------------------------

MOUNTINFO = """\
22 1 8:1 / / rw,relatime - ext4 /dev/sda1 rw
30 22 0:40 / /shared rw - nfs4 server:/export rw
31 22 0:41 / /dev/shm rw - tmpfs tmpfs rw
32 30 0:42 / /shared/scratch rw - lustre mds@tcp:/scratch rw
"""


def test_filesystem_type_takes_the_longest_mount_point(tmp_path):
    mi = tmp_path / "mountinfo"
    mi.write_text(MOUNTINFO)
    assert slurm.filesystem_type("/shared/run1", str(mi)) == ("nfs4", "/shared")
    assert slurm.filesystem_type("/shared/scratch/x", str(mi)) == ("lustre", "/shared/scratch")
    assert slurm.filesystem_type("/sharedother/x", str(mi)) == ("ext4", "/")
    assert slurm.filesystem_type("/dev/shm/out", str(mi)) == ("tmpfs", "/dev/shm")


def test_shared_check_refuses_memory_folders_and_warns_where_it_cannot_tell():
    kinds = {"/net": ("nfs4", "/net"), "/mem": ("tmpfs", "/dev/shm"), "/disk": ("ext4", "/")}
    fs = lambda p: kinds[p]  # noqa: E731
    other = ["node-a", "node-b"]
    assert slurm.shared_check([("--out", "/net")], other, fs) == []
    with pytest.raises(slurm.SlurmError, match=r"--out: /mem is on tmpfs"):
        slurm.shared_check([("--out", "/mem")], other, fs)
    warn = slurm.shared_check([("--out", "/disk")], other, fs)
    assert len(warn) == 1 and "cannot check" in warn[0] and "/disk" in warn[0]
    assert len(slurm.shared_check([("--out", "/disk")], None, fs)) == 1     # nodes unknown: warn
    # a single-node cluster on this machine sees every folder of it
    assert slurm.shared_check([("--out", "/mem")], [socket.gethostname()], fs) == []


# ---- the batch script ----------------------------------------------------------------

def fake_jobs(out, n=2):
    jobs = []
    for i in range(n):
        sid = f"{i:016x}"
        jobs.append(SimpleNamespace(scenario="vibrating_silo", level="smoke", table="/t/vibrating_silo.smoke.table",
                                    line=3 + i, out=str(out), description=f"row {i}", status="waiting",
                                    params=SimpleNamespace(state_id=sid), estimate_s=7200.0 * (i + 1),
                                    estimate_source="measured",
                                    path=io.run_path(str(out), "vibrating_silo", sid),
                                    log=io.log_path(str(out), "vibrating_silo", sid)))
    return jobs


def test_job_script_asks_for_an_array_requeue_and_a_stop_signal(tmp_path):
    out = tmp_path / "out dir"                                      # a space must survive quoting
    plan = slurm.group_arrays(fake_jobs(out, 3))[0]
    opts = dict(threads=2, time="01:00:00", partition="long", account="granular", force=False)
    text = slurm.job_script(plan, str(out / "slurm" / "sub"), str(out / "slurm" / "sub" / "table"), opts)
    head = [l for l in text.splitlines() if l.startswith("#SBATCH")]
    for want in ("--array=0-2", "--requeue", "--signal=B:USR1@120", "--time=01:00:00", "--partition=long",
                 "--account=granular", "--cpus-per-task=2", "--open-mode=append"):
        assert any(want in l for l in head), (want, head)
    assert "table:4" in text and "YADE_BATCH" in text and '-j "$THREADS"' in text
    script = tmp_path / "job.sh"
    script.write_text(text)
    assert subprocess.run(["bash", "-n", str(script)]).returncode == 0
    no_limit = slurm.job_script(plan, "/s", None, dict(threads=1, time=None, partition=None, account=None))
    assert "--time" not in no_limit and "--partition" not in no_limit and "--account" not in no_limit


FAKE_LAUNCHER = """#!/bin/bash
# stands for yade_noserver: records its pid and arguments, then behaves as $FAKE_RUN says
echo $$ > "$FAKE_DIR/child.pid"
echo "$@" > "$FAKE_DIR/child.args"
echo "YADE_BATCH=$YADE_BATCH SILO_OUT=$SILO_OUT" > "$FAKE_DIR/child.env"
case "$FAKE_RUN" in
  sleep) exec sleep 60 ;;
  *) exit "$FAKE_RUN" ;;
esac
"""


def _script_world(tmp_path, fake_run, restart_count=0):
    """A fake checkout and fake scontrol around one generated batch script."""
    repo = tmp_path / "repo"
    (repo / "yade_scripts").mkdir(parents=True)
    launcher = repo / "yade_scripts" / "yade_noserver"
    launcher.write_text(FAKE_LAUNCHER)
    launcher.chmod(0o755)
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    scontrol = bin_dir / "scontrol"
    scontrol.write_text(f'#!/bin/bash\necho "$@" >> {tmp_path}/scontrol.calls\n')
    scontrol.chmod(0o755)
    out = tmp_path / "out"
    sub = out / "slurm" / "sub"
    (sub / "status").mkdir(parents=True)
    (sub / "rows.json").write_text("{}")
    plan = slurm.group_arrays(fake_jobs(out, 1))[0]
    script = sub / "job.sh"
    script.write_text(slurm.job_script(plan, str(sub), str(sub / "table"),
                                       dict(threads=1, time=None, partition=None, account=None), repo=str(repo)))
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", SLURM_ARRAY_TASK_ID="0",
               SLURM_ARRAY_JOB_ID="77", SLURM_RESTART_COUNT=str(restart_count), FAKE_DIR=str(tmp_path),
               FAKE_RUN=fake_run)
    proc = subprocess.Popen(["bash", str(script)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    return proc, sub / "status" / "0.status", tmp_path / "child.pid"


def _wait_for(path, timeout=20):
    t = time.time()
    while not (os.path.exists(path) and open(path).read().strip()):
        assert time.time() - t < timeout, f"{path} never written"
        time.sleep(0.05)
    return open(path).read()


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie left to its (dead) parent counts as ended
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(") ")[1][0] != "Z"


@pytest.mark.parametrize("restart_count", [0, slurm.MAX_REQUEUES - 1])   # first and last allowed requeue
def test_stop_signal_ends_the_run_and_requeues_the_same_task(tmp_path, restart_count):
    proc, status, pidfile = _script_world(tmp_path, "sleep", restart_count)
    child = int(_wait_for(pidfile))
    proc.send_signal(signal.SIGUSR1)              # what --signal=B:USR1@LEAD sends
    t = time.time()
    while "requeued" not in (open(status).read() if status.exists() else ""):
        assert time.time() - t < 20, open(status).read()
        time.sleep(0.05)
    assert open(tmp_path / "scontrol.calls").read().split() == ["requeue", "77_0"]
    assert not _alive(child)
    proc.send_signal(signal.SIGTERM)              # SLURM ends the requeued attempt
    assert proc.wait(timeout=20) == 0
    events = [l.split()[4] for l in open(status).read().splitlines()]
    assert events == ["start", "requeued"]         # no 'terminated' for the attempt SLURM ended
    args = open(tmp_path / "child.args").read()
    assert "-n -x" in args and "vibrating_silo.py --level smoke" in args
    assert "table:3" in open(tmp_path / "child.env").read()


def test_stop_signal_after_the_last_requeue_fails_the_task(tmp_path):
    proc, status, pidfile = _script_world(tmp_path, "sleep", restart_count=slurm.MAX_REQUEUES)
    _wait_for(pidfile)
    proc.send_signal(signal.SIGUSR1)
    assert proc.wait(timeout=20) == 1
    assert not (tmp_path / "scontrol.calls").exists()
    last = open(status).read().splitlines()[-1]
    assert "reason=time-limit-requeues-used" in last and f"attempt={slurm.MAX_REQUEUES + 1}" in last


def test_sigterm_stops_the_run_and_records_it(tmp_path):
    proc, status, pidfile = _script_world(tmp_path, "sleep")
    child = int(_wait_for(pidfile))
    proc.send_signal(signal.SIGTERM)              # scancel, or the time limit itself
    assert proc.wait(timeout=20) == 143
    assert "terminated signal=TERM" in open(status).read().splitlines()[-1]
    t = time.time()
    while _alive(child):
        assert time.time() - t < 10
        time.sleep(0.05)


@pytest.mark.parametrize("rc", ["0", "3"])
def test_the_run_exit_status_is_the_task_exit_status(tmp_path, rc):
    proc, status, _ = _script_world(tmp_path, rc)
    assert proc.wait(timeout=20) == int(rc)
    assert open(status).read().splitlines()[-1].endswith(f"exit rc={rc}")


# ---- submitting with a fake sbatch ----------------------------------------------------

FAKE_SBATCH = """#!/bin/bash
# --test-only passes; the first real submission gets job 101, the second is refused
echo "$@" >> "$CALLS"
case "$1" in
  --test-only) [ -n "${FAKE_TEST_FAIL:-}" ] && { echo "sbatch: error: Batch job submission failed: $FAKE_TEST_FAIL" >&2; exit 1; }
               echo "sbatch: Job 100 to start" >&2; exit 0 ;;
esac
n=$(grep -c -- --parsable "$CALLS")
if [ "$n" = 1 ]; then echo 101; exit 0; fi
echo "sbatch: error: Batch job submission failed: Invalid account or account/partition combination specified" >&2
exit 1
"""


def _fake_slurm_bin(tmp_path):
    b = tmp_path / "fakebin"
    b.mkdir()
    (b / "sbatch").write_text(FAKE_SBATCH)
    for tool in ("scancel", "squeue", "sinfo"):
        (b / tool).write_text(f'#!/bin/bash\necho {tool} "$@" >> "$CALLS"\n'
                              + ('echo "$(hostname)"\n' if tool == "sinfo" else ""))
    for f in b.iterdir():
        f.chmod(0o755)
    return b


def test_a_refused_array_cancels_the_ones_before_it_and_removes_every_folder(tmp_path):
    b = _fake_slurm_bin(tmp_path)
    out = tmp_path / "out"
    env = dict(os.environ, PATH=f"{b}:/usr/bin:/bin", CALLS=str(tmp_path / "calls"))
    res = driver(["--scheduler", "slurm", "--level", "smoke", "--only", "pea_silo", "vibrating_silo",
                  "--account", "granular", "--out", str(out)], env=env)
    assert res.returncode == 2, res.stdout + res.stderr
    errs = error_lines(res)
    assert len(errs) == 1 and "--account granular" in errs[0] and "Invalid account" in errs[0]
    assert "101" in errs[0]                                     # said: cancelled
    calls = open(tmp_path / "calls").read().splitlines()
    assert "scancel 101" in calls
    assert sum("--test-only" in c for c in calls) == 2          # both checked before any was submitted
    assert os.listdir(out / "slurm") == []


def test_test_only_refusal_submits_nothing(tmp_path):
    b = _fake_slurm_bin(tmp_path)
    out = tmp_path / "out"
    env = dict(os.environ, PATH=f"{b}:/usr/bin:/bin", CALLS=str(tmp_path / "calls"),
               FAKE_TEST_FAIL="Invalid partition name specified")
    res = driver(["--scheduler", "slurm", "--level", "smoke", "--only", "vibrating_silo", "--partition", "gpu",
                  "--out", str(out)], env=env)
    assert res.returncode == 2
    errs = error_lines(res)
    assert len(errs) == 1 and "--partition gpu" in errs[0] and "Invalid partition" in errs[0]
    assert not any("--parsable" in c for c in open(tmp_path / "calls").read().splitlines())
    assert os.listdir(out / "slurm") == []


# ---- collecting -----------------------------------------------------------------------

def _complete_run(path, scenario, state_id):
    rec = io.RunRecord(scenario=scenario, state_id=state_id, params={}, settings={"level": "smoke"},
                       time_series={"time": io.Series(np.arange(3.0), "s", "time")}, completed=True)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    io.write_run(path, rec)


def _submission(out, name, job_id, at, rows):
    sub = out / "slurm" / name
    for d in ("logs", "status"):
        (sub / d).mkdir(parents=True)
    io.write_json(str(sub / "rows.json"), dict(rows=rows))
    io.write_json(str(sub / "submitted.json"), dict(job_id=job_id, submitted_at=at))
    return sub


def _row(i, sid, desc):
    return dict(index=i, scenario="vibrating_silo", level="smoke", line=3 + i, state_id=sid, description=desc,
                run_file=f"vibrating_silo/runs/{sid}.h5", run_log=f"vibrating_silo/logs/{sid}.log")


def test_collect_names_every_row_that_is_not_complete(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    rows = [_row(0, "a" * 16, "done"), _row(1, "b" * 16, "cancelled"), _row(2, "c" * 16, "never"),
            _row(3, "d" * 16, "running"), _row(4, "e" * 16, "killed"), _row(5, "f" * 16, "timeout")]
    sub = _submission(out, "s1", "41", 1.0, rows)
    _complete_run(str(out / rows[0]["run_file"]), "vibrating_silo", "a" * 16)
    (sub / "status" / "1.status").write_text("t job=41_1 attempt=1 host=n1 start\n"
                                             "t job=41_1 attempt=1 host=n1 terminated signal=TERM\n")
    (sub / "logs" / "41_1.log").write_text("slurmstepd: error: *** JOB 47 ON n1 CANCELLED AT 2026-01-01 ***\n")
    (sub / "status" / "4.status").write_text("t job=41_4 attempt=2 host=n2 start\n")
    (sub / "status" / "5.status").write_text("t job=41_5 attempt=11 host=n2 exit rc=143 "
                                             "reason=time-limit-requeues-used\n")
    # an older submission of row 'b' is ignored: the latest one counts
    _submission(out, "s0", "40", 0.5, [_row(0, "b" * 16, "cancelled")])
    monkeypatch.setattr(slurm, "squeue_tasks", lambda ids, sbatch: {("41", 3): "RUNNING"})
    n_open = slurm.collect(str(out))
    text = capsys.readouterr().out
    assert n_open == 5
    assert "6 submitted row(s): 1 complete, 1 running, 3 failed, 1 missing" in text
    assert f"FAILED vibrating_silo {'b' * 16} (cancelled): job 41_1, terminated by SIGTERM" in text
    assert "SLURM: JOB 47 ON n1 CANCELLED AT 2026-01-01" in text
    assert str(sub / "logs" / "41_1.log") in text and str(out / "vibrating_silo" / "logs" / ("b" * 16 + ".log")) in text
    assert f"MISSING vibrating_silo {'c' * 16} (never): job 41_2" in text
    assert f"RUNNING vibrating_silo {'d' * 16} (running): job 41_3" in text
    assert "killed hard" in text and "time-limit-requeues-used" in text
    status = json.load(open(out / "slurm" / "status.json"))
    assert {r["state_id"][0]: r["state"] for r in status["rows"]} == dict(
        a="complete", b="failed", c="missing", d="running", e="failed", f="failed")


def test_collect_without_squeue_says_so(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    _submission(out, "s1", "41", 1.0, [_row(0, "a" * 16, "x")])
    monkeypatch.setattr(slurm, "squeue_tasks", lambda ids, sbatch: None)
    assert slurm.collect(str(out)) == 1
    text = capsys.readouterr().out
    assert "missing or queued" in text and "squeue could not be asked" in text


def test_cost_lines_give_cpu_hours_and_name_rows_longer_than_the_limit(tmp_path):
    jobs = fake_jobs(tmp_path, 2)              # 2 and 4 CPU-h
    jobs.append(fake_jobs(tmp_path, 3)[2])
    jobs[2].estimate_s, jobs[2].estimate_source = None, "not measured"
    lines = slurm.cost_lines(jobs, threads=1, limit_s=3 * 3600)
    assert any(jobs[0].params.state_id in l and " 2 " in l for l in lines)
    assert any("total 6 CPU-h for 3 row(s), 1 not measured" in l for l in lines)
    notes = [l for l in lines if "note:" in l]
    assert len(notes) == 1 and jobs[1].params.state_id in notes[0]
    assert not [l for l in slurm.cost_lines(jobs, threads=2, limit_s=3 * 3600) if "note:" in l]


# ---- a real cluster -------------------------------------------------------------------

#: SILO_SLURM_TEST=0 skips the cluster tests, =1 requires them; unset: they run where a
#: cluster can start (root, namespaces; the SLURM packages are installed when missing)
CLUSTER_TEST = os.environ.get("SILO_SLURM_TEST", "")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if CLUSTER_TEST == "0":
        pytest.skip("real SLURM cluster test skipped (SILO_SLURM_TEST=0)")
    import slurm_cluster
    reason = slurm_cluster.why_not()
    if reason:
        if CLUSTER_TEST == "1":
            pytest.fail(f"SILO_SLURM_TEST=1 but no test cluster can start here: {reason}")
        pytest.skip(f"no SLURM test cluster here: {reason}")
    c = slurm_cluster.SlurmCluster(str(tmp_path_factory.mktemp("slurm_cluster")))
    c.start()
    yield c
    c.stop()


def run_all(cluster, args, timeout=600):
    return cluster.run(["./run_all.sh", *args], timeout=timeout, cwd=REPO)


def test_slurm_cluster_has_no_routable_address(cluster):
    links = cluster.run(["ip", "-o", "link"]).stdout.splitlines()
    assert [l.split(":")[1].strip() for l in links] == ["lo"]
    addrs = cluster.run(["ip", "-o", "-4", "addr"]).stdout.split()
    assert all(a.startswith("127.") for a in addrs if "/" in a and "." in a)
    assert cluster.listening()                  # slurmctld and slurmd listen, in there only


def test_slurm_cluster_refused_partition_submits_nothing(cluster, tmp_path):
    out = tmp_path / "out"
    res = run_all(cluster, ["--scheduler", "slurm", "--level", "smoke", "--only", "vibrating_silo",
                            "--partition", "nosuch", "--out", str(out)])
    assert res.returncode == 2, res.stdout + res.stderr
    errs = error_lines(res)
    assert len(errs) == 1 and "--partition nosuch" in errs[0] and "Invalid partition" in errs[0]
    assert os.listdir(out / "slurm") == [] and cluster.tasks() == {}


def _submission_of(out, scenario):
    subs = [s for s in slurm.submissions(str(out)) if s["rows"][0]["scenario"] == scenario]
    return subs[-1]


def _task_running_mid_run(cluster, job, run_log, scenario, state_id, timeout=900):
    """Wait until ``job`` runs and its run log shows a progress line (the run is under way)."""
    t = time.time()
    tag = f"[{scenario} {state_id[:8]}]"
    while time.time() - t < timeout:
        state = cluster.tasks().get(job, ("", ""))[0]
        text = open(run_log).read() if os.path.exists(run_log) else ""
        if state == "RUNNING" and tag in text:
            assert "wrote" not in text, f"{job} finished before it could be stopped mid-run"
            return
        time.sleep(0.2)
    raise TimeoutError(f"{job} not running mid-run after {timeout} s: {cluster.tasks()}")


def test_slurm_cluster_smoke_level_cancel_requeue_collect_resubmit(cluster, tmp_path):
    out = tmp_path / "out"
    from silolib.params import scenarios
    from yade_scripts.driver import plan_jobs
    planned = plan_jobs(scenarios(), "smoke", str(tmp_path / "plan"), False)
    n_tables = len({j.scenario for j in planned})        # one job array per smoke table
    t0 = time.time()
    res = run_all(cluster, ["--scheduler", "slurm", "--level", "smoke", "--time", "00:30:00", "--out", str(out)])
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{len(planned)} rows: 0 complete, 0 already queued, {len(planned)} to submit as {n_tables} job array(s)" \
        in res.stdout
    for j in planned:                                   # each row's estimated CPU-hours, before submitting
        assert any(j.params.state_id in l and j.scenario in l for l in res.stdout.splitlines())
    assert len(slurm.submissions(str(out))) == n_tables
    # submitting again while the arrays are queued adds nothing
    again = run_all(cluster, ["--scheduler", "slurm", "--level", "smoke", "--out", str(out)])
    assert again.returncode == 0 and "nothing to submit" in again.stdout, again.stdout
    assert len(slurm.submissions(str(out))) == n_tables

    pea = _submission_of(out, "pea_silo")
    rows = {r["description"]: r for r in pea["rows"]}
    cancelled, requeued = rows["wet_smoke"], rows["dry_smoke"]
    job_c, job_r = (f"{pea['job_id']}_{r['index']}" for r in (cancelled, requeued))
    _task_running_mid_run(cluster, job_c, str(out / cancelled["run_log"]), "pea_silo", cancelled["state_id"])
    assert cluster.run(["scancel", job_c]).returncode == 0
    _task_running_mid_run(cluster, job_r, str(out / requeued["run_log"]), "pea_silo", requeued["state_id"])
    # the time-limit warning, as --signal=B:USR1@LEAD sends it to the batch shell
    assert cluster.run(["scancel", "--signal=USR1", "--batch", job_r]).returncode == 0

    def release_requeued(tasks):
        # SLURM holds a requeued task ~2 min (BeginTime); let it start now
        if tasks.get(job_r, ("", ""))[1] == "BeginTime":
            cluster.run(["scontrol", "update", f"JobId={job_r}", "StartTime=now"])
    cluster.wait_empty(1500, release_requeued)
    t_arrays = time.time() - t0

    res = run_all(cluster, ["--collect", "--out", str(out)])
    assert res.returncode == 1, res.stdout + res.stderr
    assert f"{len(planned)} submitted row(s): {len(planned) - 1} complete, 1 failed" in res.stdout
    line = next(l for l in res.stdout.splitlines() if l.startswith("[slurm] FAILED"))
    assert f"pea_silo {cancelled['state_id']} (wet_smoke): job {job_c}, terminated by SIGTERM" in line
    slurm_log = os.path.join(pea["folder"], "logs", f"{job_c}.log")
    assert f"SLURM log {slurm_log}" in res.stdout and "CANCELLED" in open(slurm_log).read()
    assert f"run log   {out / cancelled['run_log']}" in res.stdout
    assert os.path.exists(out / "REPORT.md")            # the complete rows are analysed and reported
    status_r = open(os.path.join(pea["folder"], "status", f"{requeued['index']}.status")).read()
    assert "attempt=1" in status_r and "requeued" in status_r and status_r.splitlines()[-1].endswith(
        "attempt=2 host=silotest exit rc=0"), status_r
    assert io.is_complete(str(out / requeued["run_file"]), "pea_silo")

    t1 = time.time()
    res = run_all(cluster, ["--scheduler", "slurm", "--level", "smoke", "--time", "00:30:00", "--out", str(out)])
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{len(planned) - 1} complete, 0 already queued, 1 to submit as 1 job array(s)" in res.stdout
    newest = slurm.submissions(str(out))[-1]
    assert [r["state_id"] for r in newest["rows"]] == [cancelled["state_id"]]
    cluster.wait_empty(900)
    t_resubmit = time.time() - t1

    res = run_all(cluster, ["--collect", "--out", str(out)])
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{len(planned)} submitted row(s): {len(planned)} complete" in res.stdout
    status = json.load(open(out / "slurm" / "status.json"))
    assert len(status["rows"]) == len(planned) and all(r["state"] == "complete" for r in status["rows"])
    assert os.path.getsize(out / "REPORT.md") > 0 and os.path.exists(out / "REPORT.html")
    redraw = run_all(cluster, ["--redraw", "--out", str(out)])
    assert redraw.returncode == 0 and f"{len(planned)} complete" in redraw.stdout

    # the same run files as a local run: one per planned row, by state_id, complete
    for s in scenarios():
        want = sorted(f"{j.params.state_id}.h5" for j in planned if j.scenario == s)
        assert sorted(os.path.basename(p) for p in io.run_files(str(out), s)) == want, s
        assert len(io.completed_runs(str(out), s)) == len(want)
    # and the vibrating rows bitwise equal to a local run of them (one YADE thread)
    local = tmp_path / "local"
    res = driver(["--level", "smoke", "--only", "vibrating_silo", "--out", str(local), "-j", "1"], timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    for path in io.run_files(str(local), "vibrating_silo"):
        a = io.read_run(path)
        b = io.read_run(str(out / "vibrating_silo" / "runs" / os.path.basename(path)))
        assert sorted(a.attrs) == sorted(b.attrs) and a.params == b.params and a.settings == b.settings
        for group in ("time_series", "fields"):
            ga, gb = getattr(a, group), getattr(b, group)
            assert sorted(ga) == sorted(gb)
            for name in ga:
                assert np.array_equal(ga[name].data, gb[name].data, equal_nan=True), (path, name)   # NaN: an empty profile bin
    print(f"\n[slurm test] arrays with cancel + requeue {t_arrays:.0f} s, resubmission {t_resubmit:.0f} s, "
          f"whole flow {time.time() - t0:.0f} s")
