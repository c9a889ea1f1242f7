"""Speed-up of YADE's MPI module (``yade.mpy``) and of OpenMP threads on a reduced scene,
measured on this machine; the numbers behind docs/SCALING.md.

    /usr/bin/python3 benchmarks/mpi_scaling.py mpi [--case viscel] [--n 4000] [--steps 2000]
        [--reps 3] [--ranks 0 2 3] [--json FILE]
    /usr/bin/python3 benchmarks/mpi_scaling.py threads [--reps 3] [--json FILE]

``mpi``: a packing of ``--n`` grains is settled once (serial), saved, and then
discharged for ``--steps`` steps from that identical saved state by the serial run
(``--ranks 0``: YADE without MPI) and by ``mpiexec -n R`` (R ranks = 1 master holding the
walls + R-1 workers holding the grains), every repetition in a random order.  Reported
per rank count: wall time of the timed steps (the slowest rank's), CPU time summed over
the ranks and of the busiest worker, median and spread (min–max) over the repetitions;
the speed-up against the serial median; the communication share = the workers' time in
the four PyRunners mpy inserts around the integrator (state exchange, force
exchange, collision check with its allreduce) over their whole engine time; the
distance of the final grain states to the serial run's (``mpi_features.compare``).

``threads``: each scenario's scene at a reduced size (the case of ``mpi_scene.py``
with that scenario's particle shape and contact law, see ``SCENARIO_CASES``), settled
once, then timed at -j1 and -j2 from the saved state, in random order.

The machine has 2 cores shared with other work: the load average is recorded with
every run; CPU times are the robust numbers, wall times depend on the neighbours.
"""
import argparse
import json
import os
import random
import shutil
import statistics
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mpi_launch  # noqa: E402
from mpi_features import PERTURBATION_M, compare, outside_box, state_array  # noqa: E402

MPY_EXCHANGE = ("sendRecvStatesRunner", "isendRecvForcesRunner", "waitForcesRunner", "collisionChecker")
# scenario -> (mpi_scene case, grains, settle steps): the scenario's particle shape and
# contact law at a reduced size (the geometry is the slot silo of mpi_scene.py for all)
SCENARIO_CASES = {
    "soybean_silo": ("clumps", 600, 2500),            # Hertz–Mindlin + rolling moment, 4-sphere clumps
    "vibrating_silo": ("moving_facets", 2000, 6000),  # linear ViscEl spheres, HarmonicMotionEngine floor
    "silo_bottoms_2d": ("bottoms_2d", 2500, 6000),    # its own discs, contacts and step (flat bottom)
    "pea_silo (dry)": ("viscel", 2000, 6000),         # linear ViscEl spheres
    "pea_silo (wet)": ("capillary", 2000, 6000),      # ViscElCap liquid bridges
}


def summary(values):
    """median, min, max of a list (None when empty)."""
    values = [v for v in values if v is not None]
    if not values:
        return None
    return dict(median=statistics.median(values), min=min(values), max=max(values), n=len(values))


def settle(case, n, steps, workdir, extra=()):
    """Settle a packing serially once and save it; returns (path, the save run's result)."""
    path = os.path.join(workdir, f"{case}_{n}.yade.bz2")
    r = mpi_launch.run_scene(0, 1, ["--case", case, "--n", n, "--steps", steps, "--save", path] + list(extra))
    if "error" in r:
        sys.exit(f"settling {case} ({n} grains) failed:\n{r['error'][-3000:]}")
    print(f"settled {case}: {n} grains, {steps} steps, {r['cpu_s']:.1f} CPU s, {r['n_interactions']} "
          f"interactions, load {os.getloadavg()[0]:.1f}", flush=True)
    return path, r


def per_run(r):
    """The numbers of one timed run."""
    ranks = r["ranks"]
    workers = [x for x in ranks if x["rank"] > 0] or ranks
    eng = [x["engines"] for x in workers]
    total = [sum(v[0] for v in e.values()) for e in eng]
    exch = [sum(e.get(k, [0.0, 0])[0] for k in MPY_EXCHANGE) for e in eng]
    steps = r["steps"] - r["early_steps"]
    return dict(wall_s=max(x["wall_s"] for x in ranks), cpu_total_s=sum(x["cpu_s"] for x in ranks),
                cpu_busiest_worker_s=max(x["cpu_s"] for x in workers),
                cpu_master_s=ranks[0]["cpu_s"] if r["parallel"] else None,
                exchange_share=(sum(exch) / sum(total)) if r["parallel"] and sum(total) > 0 else 0.0,
                exchange_share_per_worker=[ex / t if t else None for ex, t in zip(exch, total)],
                owned_per_worker=[x["n_owned"] for x in workers], steps=steps,
                collider_calls=[x["engines"].get("collider", [0, 0])[1] for x in ranks],
                load_average=r["load_average"][0], threads=r["threads"], ranks=r["ranks_total"])


def mpi_study(a):
    workdir = tempfile.mkdtemp(prefix="mpi_scaling_")
    packing, settle_run = settle(a.case, a.n, a.settle_steps, workdir)
    args = ["--case", a.case, "--n", a.n, "--load", packing, "--discharge", "--steps", a.steps,
            "--early", a.early]
    rng = random.Random(a.seed)
    runs = {R: [] for R in a.ranks}
    for rep in range(a.reps):
        order = list(a.ranks)
        rng.shuffle(order)
        for R in order:
            r = mpi_launch.run_scene(R, 1, args + (["--realloc", a.realloc] if R and a.realloc else []))
            if "error" in r:
                print(f"rep {rep} ranks {R}: FAILED\n{r['error'][-2000:]}", flush=True)
                runs[R].append(dict(error=r["error"][-3000:]))
                continue
            r["numbers"] = per_run(r)
            runs[R].append(r)
            x = r["numbers"]
            print(f"rep {rep} ranks {R}: wall {x['wall_s']:.2f} s, CPU {x['cpu_total_s']:.2f} s "
                  f"(busiest worker {x['cpu_busiest_worker_s']:.2f} s), exchange {100 * x['exchange_share']:.0f} %, "
                  f"load {x['load_average']:.1f}", flush=True)
    serial = [r for r in runs.get(0, []) if "error" not in r]
    ref = serial[0] if serial else None
    # yardstick of round-off growth: the serial run with one grain moved by 1e-13 m
    yard = mpi_launch.run_scene(0, 1, args + ["--perturb", PERTURBATION_M])
    yardstick = compare(ref, yard) if ref is not None and "error" not in yard else None
    shutil.rmtree(workdir)   # the saved packing (this study's own temporary folder)
    table = {}
    for R, rs in runs.items():
        ok = [r for r in rs if "error" not in r]
        nums = [r["numbers"] for r in ok]
        row = dict(failed=len(rs) - len(ok),
                   wall_s=summary([x["wall_s"] for x in nums]),
                   cpu_total_s=summary([x["cpu_total_s"] for x in nums]),
                   cpu_busiest_worker_s=summary([x["cpu_busiest_worker_s"] for x in nums]),
                   cpu_master_s=summary([x["cpu_master_s"] for x in nums]),
                   exchange_share=summary([x["exchange_share"] for x in nums]),
                   load_average=summary([x["load_average"] for x in nums]),
                   owned_per_worker=nums[0]["owned_per_worker"] if nums else None,
                   collider_calls=nums[0]["collider_calls"] if nums else None)
        if ref is not None and ok:
            row["vs_serial"] = [compare(ref, r) for r in ok]
        table[R] = row
    if serial and table[0]["wall_s"]:
        for R, row in table.items():
            if row["wall_s"]:
                row["speedup_wall"] = table[0]["wall_s"]["median"] / row["wall_s"]["median"]
                row["cpu_efficiency"] = table[0]["cpu_total_s"]["median"] / row["cpu_total_s"]["median"]
                row["speedup_if_own_cores"] = (table[0]["cpu_total_s"]["median"]
                                               / row["cpu_busiest_worker_s"]["median"])
    n_steps = a.steps - a.early
    print(f"\n# mpy on {a.case}: {a.n} grains, discharge from one saved packing, {n_steps} timed steps, "
          f"{a.reps} repetitions in random order, nproc={os.cpu_count()}")
    print("| ranks | wall s (median, min–max) | CPU s all ranks | CPU s busiest worker | exchange share "
          "| speed-up (wall) | CPU efficiency | load |")
    print("|---|---|---|---|---|---:|---:|---|")
    for R, row in table.items():
        if not row["wall_s"]:
            print(f"| {R or 'serial'} | failed ({row['failed']}) | | | | | | |")
            continue
        w, c, b, e, ld = (row[k] for k in ("wall_s", "cpu_total_s", "cpu_busiest_worker_s", "exchange_share",
                                           "load_average"))
        print(f"| {R or 'serial'} | {w['median']:.2f} ({w['min']:.2f}–{w['max']:.2f}) | "
              f"{c['median']:.2f} ({c['min']:.2f}–{c['max']:.2f}) | {b['median']:.2f} | "
              f"{100 * e['median']:.0f} % ({100 * e['min']:.0f}–{100 * e['max']:.0f}) | "
              f"{row.get('speedup_wall', float('nan')):.2f} | {row.get('cpu_efficiency', float('nan')):.2f} | "
              f"{ld['median']:.1f} |")
    print("\n| run | early rms Δx/d | final rms Δx/d | final max Δx/d | Δ mean z / d | Δ Σv² | Δ facet force |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    rows = [(f"serial, one grain moved {PERTURBATION_M:g} m", yardstick)]
    rows += [(f"mpiexec -n {R}", table[R]["vs_serial"][0]) for R in a.ranks if R and table[R].get("vs_serial")]
    for name, c in rows:
        if c is not None:
            print(f"| {name} | {c['early_rms_dx_over_d']:.2g} | {c['final_rms_dx_over_d']:.2g} | "
                  f"{c['final_max_dx_over_d']:.2g} | {c['mean_z_diff_over_d']:+.2g} | {c['sum_v2_rel_diff']:+.2g} | "
                  f"{c['facet_force_rel_diff']:+.2g} |")
    return dict(study="mpi", case=a.case, n=a.n, steps=a.steps, early=a.early, reps=a.reps,
                settle=settle_run, yardstick=yardstick, table={str(k): v for k, v in table.items()},
                runs={str(R): [{k: v for k, v in r.items() if k not in ("early", "final", "grains", "force_series")}
                               for r in rs] for R, rs in runs.items()})


def threads_study(a):
    workdir = tempfile.mkdtemp(prefix="mpi_threads_")
    rng = random.Random(a.seed)
    out = {}
    for scen, (case, n, settle_steps) in SCENARIO_CASES.items():
        if a.only and scen not in a.only:
            continue
        packing, settle_run = settle(case, n, settle_steps, workdir)
        args = ["--case", case, "--n", n, "--load", packing, "--discharge", "--steps", a.steps, "--early", a.early]
        res = {1: [], 2: []}
        for rep in range(a.reps):
            order = [1, 2]
            rng.shuffle(order)
            for j in order:
                r = mpi_launch.run_scene(0, j, args)
                if "error" in r:
                    print(f"{scen} -j{j}: FAILED\n{r['error'][-2000:]}", flush=True)
                    continue
                x = per_run(r)
                x["particle_steps_per_wall_s"] = n * x["steps"] / x["wall_s"]
                x["particle_steps_per_cpu_s"] = n * x["steps"] / x["cpu_total_s"]
                x["engines"] = r["ranks"][0]["engines"]
                # a timing of a broken scene is no timing: grains through a wall are counted
                x["outside"] = outside_box(state_array(r["final"], r["grains"])[:, :3], r["box"], r["grain_size"])
                res[j].append(x)
                print(f"{scen} -j{j}: {x['wall_s']:.2f} s wall, {x['cpu_total_s']:.2f} CPU s, "
                      f"{x['particle_steps_per_wall_s']:.3g} particle-steps/s, load {x['load_average']:.1f}, "
                      f"{x['outside']} grains outside the silo", flush=True)
        row = {f"j{j}": dict(wall_s=summary([x["wall_s"] for x in res[j]]),
                             cpu_s=summary([x["cpu_total_s"] for x in res[j]]),
                             particle_steps_per_wall_s=summary([x["particle_steps_per_wall_s"] for x in res[j]]),
                             load_average=summary([x["load_average"] for x in res[j]]),
                             runs=res[j]) for j in (1, 2)}
        if row["j1"]["wall_s"] and row["j2"]["wall_s"]:
            row["speedup_j2_median"] = row["j1"]["wall_s"]["median"] / row["j2"]["wall_s"]["median"]
            row["speedup_j2_best"] = row["j1"]["wall_s"]["min"] / row["j2"]["wall_s"]["min"]
        out[scen] = dict(case=case, n=n, settle=settle_run, **row)
    shutil.rmtree(workdir)   # the saved packings (this study's own temporary folder)
    print(f"\n# OpenMP threads, {a.steps - a.early} timed steps of a discharge from a settled packing, "
          f"{a.reps} repetitions, random order, nproc={os.cpu_count()}")
    print("| scenario | case | particles | -j1 wall s | -j2 wall s | -j2/-j1 (medians) | -j2/-j1 (best runs) "
          "| -j1 particle-steps/s | load |")
    print("|---|---|---:|---|---|---:|---:|---:|---|")
    for scen, r in out.items():
        w1, w2 = r["j1"]["wall_s"], r["j2"]["wall_s"]
        if not (w1 and w2):
            print(f"| {scen} | {r['case']} | {r['n']} | failed | | | | | |")
            continue
        print(f"| {scen} | {r['case']} | {r['n']} | {w1['median']:.2f} ({w1['min']:.2f}–{w1['max']:.2f}) | "
              f"{w2['median']:.2f} ({w2['min']:.2f}–{w2['max']:.2f}) | {r['speedup_j2_median']:.2f} | "
              f"{r['speedup_j2_best']:.2f} | {r['j1']['particle_steps_per_wall_s']['median']:.3g} | "
              f"{r['j1']['load_average']['median']:.1f}/{r['j2']['load_average']['median']:.1f} |")
    return dict(study="threads", steps=a.steps, early=a.early, reps=a.reps, scenarios=out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", choices=("mpi", "threads"))
    ap.add_argument("--case", default="viscel", help="mpi study: the mpi_scene.py case")
    ap.add_argument("--n", type=int, default=4000, help="mpi study: grains")
    ap.add_argument("--settle-steps", type=int, default=10000)
    ap.add_argument("--steps", type=int, default=2000, help="steps per run; the first --early are not timed")
    ap.add_argument("--early", type=int, default=100, help="untimed steps first (the split)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--ranks", type=int, nargs="+", default=[0, 2, 3],
                    help="0 = serial YADE, R >= 2 = mpiexec -n R")
    ap.add_argument("--realloc", type=int, default=0, help="mpy.REALLOCATE_FREQUENCY for the MPI runs")
    ap.add_argument("--only", nargs="+", help="threads study: these scenarios only")
    ap.add_argument("--seed", type=int, default=1, help="of the random run order")
    ap.add_argument("--json", help="write every number here")
    a = ap.parse_args()
    if a.reps < 1 or a.steps <= a.early:
        ap.error("--reps must be >= 1 and --steps > --early")
    res = mpi_study(a) if a.study == "mpi" else threads_study(a)
    res["load_average_end"] = list(os.getloadavg())
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as f:
            json.dump(res, f, indent=1)
        os.replace(tmp, a.json)


if __name__ == "__main__":
    main()
