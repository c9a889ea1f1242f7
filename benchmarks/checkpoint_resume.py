"""What a resume changes, and what checkpoints cost (results in docs/CHECKPOINTS.md).

    /usr/bin/python3 benchmarks/checkpoint_resume.py tolerance [--cases NAME ...] [--resumes K] [--store]
    /usr/bin/python3 benchmarks/checkpoint_resume.py add --case NAME DIR [DIR ...]
    /usr/bin/python3 benchmarks/checkpoint_resume.py cost [--seconds S] [--period P]

``tolerance``: for each case (one smoke row per contact law, tests/checkpoint_runs.py) an
uninterrupted run, then K runs that each continue from one checkpoint of their own at a
step spread over the run (written and reloaded in the same process: bit for bit what a
killed and rerun job does from that checkpoint, tests/test_checkpoint.py).  YADE's load
is not bitwise transparent (docs/CHECKPOINTS.md), so every resumed run ends elsewhere on
its chaotic trajectory; the spread of its headlines (and of the numbers every discharge
has: tests/checkpoint_runs.run_numbers) around the uninterrupted run is the resume's
effect.  Per number: the deviations, their rms and largest value, and the
tolerance the checkpoint test uses, max(4 rms, 2 x largest): the test resumes twice, at
kill points this sampling does not cover, and a new resume exceeds the largest of n with
probability 1/(n + 1) (1.5 x largest was exceeded twice, by 0.2 % and 0.3 %).  ``--store`` writes them
to docs/checkpoint_resume.json (read by the test).

``add``: fold the killed-and-rerun files of the checkpoint test (``pytest
--basetemp=DIR``: ``DIR/<case>0/killed`` against ``DIR/<case>0/uninterrupted``) into the
stored deviations of their case and recompute its tolerances with the same rule: the
test's own two-resume realisations, which the single resumes above may not bracket.

``cost``: the soybean scene (``--level``, ``--set``) run with a checkpoint every
``--period`` s until it ends or ``--seconds`` pass; each checkpoint's meta gives its
write time, size and scene size (the pour fills the scene: a range of sizes in one run);
the load time is measured on the newest checkpoint left on disk.  Prints the rows as
JSON (docs/CHECKPOINTS.md turns them into the cost per clump and per run).
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from tests import checkpoint_runs as cr  # noqa: E402

STORE = os.path.join(REPO, "docs", "checkpoint_resume.json")
FRACTIONS_OF_RUN = (0.05, 0.15, 0.3, 0.45, 0.6, 0.75, 0.85, 0.95)


def _commit():
    try:
        return subprocess.run(["git", "-C", REPO, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def tolerance(cases, k):
    out = {}
    stamp = dict(measured_on=time.strftime("%Y-%m-%d"), commit=_commit(), host_cores=os.cpu_count())
    with tempfile.TemporaryDirectory(prefix="ckpt_tol_") as tmp:
        for case in cases:
            sc = cr.CASES[case]["scenario"]
            ref_dir = os.path.join(tmp, case, "reference")
            res = cr.run_row(case, ref_dir)
            if res.returncode != 0:
                raise SystemExit(f"{case}: reference run failed: {res.stderr[-2000:]}")
            ref = cr.record(ref_dir, case)
            h_ref = cr.run_numbers(ref, sc)
            steps = cr.tick_steps(int(ref.attrs["n_steps"]), FRACTIONS_OF_RUN[:k] if k <= len(FRACTIONS_OF_RUN)
                                  else np.linspace(0.05, 0.95, k))
            runs = []
            for step in steps:
                d = os.path.join(tmp, case, f"resume_{step}")
                res = cr.run_row(case, d, reload_at=[step])
                if res.returncode != 0:
                    raise SystemExit(f"{case}: run resumed at step {step} failed: {res.stderr[-2000:]}")
                rec = cr.record(d, case)
                r = rec.attrs["resumes"][0]
                prefix = cr.prefix_differences(ref, rec, r["time_s"])
                runs.append(dict(step=step, time_s=r["time_s"], phase=r["phase"],
                                 bridges_reformed=r.get("bridges_reformed", 0),
                                 bridges_not_reformed=r.get("bridges_not_reformed", 0),
                                 prefix_bitwise_equal=not prefix, numbers=cr.run_numbers(rec, sc)))
                print(f"{case}: resumed at step {step} ({r['phase']}, t = {r['time_s']:.4g} s): "
                      + ", ".join(f"{key} {v}" for key, v in runs[-1]["numbers"].items()), flush=True)
            heads = {}
            for key, v0 in h_ref.items():
                devs = [run["numbers"][key] - v0 for run in runs
                        if v0 is not None and run["numbers"][key] is not None]
                missing = sum(1 for run in runs if (run["numbers"][key] is None) != (v0 is None))
                if devs:
                    rms, largest, tol = tolerance_of(devs)
                else:
                    rms = largest = tol = None
                heads[key] = dict(reference=v0, deviations=devs, rms=rms, max_abs=largest, tolerance=tol,
                                  relative_tolerance=(tol / abs(v0)) if tol is not None and v0 else None,
                                  undefined_in_one_run=missing)
            out[case] = dict(scenario=sc, law=cr.CASES[case]["law"], sets=cr.CASES[case]["sets"],
                             reference_steps=int(ref.attrs["n_steps"]), resumes=runs, numbers=heads,
                             load_average_end=list(os.getloadavg()), **stamp)
    return out


def _write_store(obj):
    """docs/checkpoint_resume.json, written under a temporary name and renamed."""
    tmp = STORE + ".part"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)
    os.replace(tmp, STORE)


def tolerance_of(devs):
    """(rms, largest |deviation|, tolerance max(4 rms, 2 x largest)) of a list of deviations."""
    rms = float(np.sqrt(np.mean(np.square(devs))))
    largest = float(np.max(np.abs(devs)))
    return rms, largest, max(4 * rms, 2.0 * largest)


def add_kill_tests(case, dirs):
    """Append the deviations of the checkpoint test's killed-and-rerun files in ``dirs``
    (each against its own uninterrupted file) to the stored case and recompute its
    tolerances; returns the updated case."""
    store = json.load(open(STORE))
    entry = store["cases"][case]
    sc = cr.CASES[case]["scenario"]
    added = entry.setdefault("kill_tests", [])
    for d in dirs:
        base = os.path.join(d, f"{case}0")
        resumed, plain = cr.record(os.path.join(base, "killed"), case), cr.record(os.path.join(base, "uninterrupted"), case)
        got, ref = cr.run_numbers(resumed, sc), cr.run_numbers(plain, sc)
        added.append(dict(folder=os.path.abspath(d), resumes=[(r["phase"], r["iter"]) for r in resumed.attrs["resumes"]],
                          added_at_commit=_commit(), numbers=got))
        for key, h in entry["numbers"].items():
            if got[key] is None or ref[key] is None:
                if (got[key] is None) != (ref[key] is None):
                    h["undefined_in_one_run"] = h.get("undefined_in_one_run", 0) + 1
                continue
            h["deviations"].append(got[key] - ref[key])
    for h in entry["numbers"].values():
        if h["deviations"]:
            h["rms"], h["max_abs"], h["tolerance"] = tolerance_of(h["deviations"])
            h["relative_tolerance"] = h["tolerance"] / abs(h["reference"]) if h["reference"] else None
    _write_store(store)
    return entry


def cost(level, sets, seconds, period):
    """Run the soybean row (``level``, ``--set`` items ``sets``) with a checkpoint every
    ``period`` s until it ends or ``seconds`` pass (then SIGKILL), reading each
    checkpoint's meta as it appears (write time and size, scene size); then time the load
    of the newest checkpoint left on disk (none when the run completed: its checkpoints
    are deleted)."""
    with tempfile.TemporaryDirectory(prefix="ckpt_cost_") as tmp:
        env = dict(os.environ, SILO_CHECKPOINT_S=str(period))
        env.pop("SILO_CHECKPOINT_RELOAD_AT", None)
        cmd = ["nice", "-n", "10", cr.LAUNCHER, "-n", "-x", os.path.join(REPO, "yade_scripts", "soybean_silo.py"),
               "--level", level, "--out", tmp] + [x for item in sets for x in ("--set", item)]
        log_path = os.path.join(tmp, "run.log")
        log = open(log_path, "w")
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=log, cwd=REPO)
        metas, t0 = {}, time.time()
        pattern = os.path.join(tmp, "soybean_silo", "checkpoints", "*", "*", "meta.json")
        while proc.poll() is None and time.time() - t0 < seconds:
            for m in glob.glob(pattern):
                if m not in metas:
                    try:
                        metas[m] = json.load(open(m))
                    except (OSError, ValueError):
                        pass
            time.sleep(0.25)
        completed = proc.poll() == 0
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        log.close()
        load = None
        left = sorted(glob.glob(os.path.join(tmp, "soybean_silo", "checkpoints", "*", "0*")))
        if left:
            probe = os.path.join(tmp, "load_probe.py")
            with open(probe, "w") as f:
                f.write("import time, json, yade\nO = yade.wrapper.Omega()\n"
                        "t0, c0 = time.time(), time.process_time()\n"
                        f"O.load({os.path.join(left[-1], 'scene.yade')!r})\n"
                        "print('LOAD ' + json.dumps(dict(wall_s=time.time() - t0, cpu_s=time.process_time() - c0, "
                        "body_slots=len(O.bodies), interactions=len(O.interactions))))\n")
            res = subprocess.run(["nice", "-n", "10", cr.LAUNCHER, "-n", "-x", probe], capture_output=True,
                                 text=True, cwd=REPO)
            lines = [ln for ln in res.stdout.splitlines() if ln.startswith("LOAD ")]
            load = json.loads(lines[0][5:]) if lines else dict(error=res.stderr[-500:])
            load["bytes"] = sum(os.path.getsize(os.path.join(left[-1], fn)) for fn in os.listdir(left[-1]))
        if not metas:
            raise SystemExit("no checkpoint written: " + open(log_path).read()[-2000:])
    rows = [dict(kind=m["kind"], phase=m["phase_name"], step=m["iter"],
                 bytes=sum(v["size"] for v in m["files"].values()), write_wall_s=m["write_wall_s"],
                 write_cpu_s=m["write_cpu_s"], body_slots=m["n_body_slots"], interactions=m["n_interactions"],
                 real_interactions=m["n_real_interactions"], run_wall_s=m["run_wall_s"], run_cpu_s=m["run_cpu_s"])
            for _, m in sorted(metas.items())]
    return dict(level=level, sets=list(sets), period_s=period, completed=completed, rows=rows, load=load,
                load_average=list(os.getloadavg()), host_cores=os.cpu_count())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    t = sub.add_parser("tolerance")
    t.add_argument("--cases", nargs="+", default=list(cr.CASES), choices=list(cr.CASES))
    t.add_argument("--resumes", type=int, default=len(FRACTIONS_OF_RUN))
    t.add_argument("--store", action="store_true")
    k = sub.add_parser("add")
    k.add_argument("--case", required=True, choices=list(cr.CASES))
    k.add_argument("dirs", nargs="+", metavar="DIR", help="pytest --basetemp folders of tests/test_checkpoint.py")
    c = sub.add_parser("cost")
    c.add_argument("--level", default="smoke")
    c.add_argument("--set", action="append", default=[], dest="sets", metavar="NAME=VALUE")
    c.add_argument("--seconds", type=float, default=600.0)
    c.add_argument("--period", type=float, default=2.0)
    a = ap.parse_args(argv)
    if a.what == "tolerance":
        if a.resumes < 2:
            ap.error("--resumes: must be >= 2")
        load0 = os.getloadavg()
        cases = tolerance(a.cases, a.resumes)
        result = dict(note="resumed smoke runs against an uninterrupted one (benchmarks/checkpoint_resume.py "
                           "tolerance); tolerance = max(4 rms, 2 x largest deviation)",
                      load_average_start=list(load0), cases=cases)
        print(json.dumps({c: {k: (h["reference"], h["tolerance"], h["relative_tolerance"])
                              for k, h in v["numbers"].items()} for c, v in cases.items()}, indent=1))
        if a.store:
            old = json.load(open(STORE)) if os.path.exists(STORE) else {}
            old_cases = old.get("cases", {})
            old_cases.update(cases)
            result["cases"] = old_cases
            _write_store(result)
            print(f"stored in {STORE}")
    elif a.what == "add":
        for d in a.dirs:
            if not os.path.isdir(os.path.join(d, f"{a.case}0")):
                ap.error(f"DIR: {d} holds no {a.case}0 folder of the checkpoint test")
        entry = add_kill_tests(a.case, a.dirs)
        print(json.dumps({k: (h["reference"], h["max_abs"], h["tolerance"]) for k, h in entry["numbers"].items()},
                         indent=1))
        print(f"stored in {STORE}")
    else:
        r = cost(a.level, a.sets, a.seconds, a.period)
        print(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
