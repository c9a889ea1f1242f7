"""Which features of our scenes YADE's MPI module (``yade.mpy``) handles: one tiny scene
per feature (``benchmarks/mpi_scene.py --case ...``), run serially (as is, and with one grain moved by a
round-off-sized distance) and under ``mpiexec -n 3`` (master + 2 workers: the smallest real domain decomposition),
compared grain by grain.

    /usr/bin/python3 benchmarks/mpi_features.py [--cases viscel clumps ...] [--n 800]
        [--steps 6000] [--json docs/mpi_features.json]

Why a perturbed serial run is in the table: MPI sums a grain's contact forces in
another order than the serial run, and a dense granular flow amplifies such round-off
exponentially.  The yardstick is the same serial run with one grain moved by
``PERTURBATION_M`` (about 1e-11 grain sizes, a round-off-sized seed): an MPI run that
differs from the serial one by no more than that agrees; one that loses grains, moves
them through a wall or lands the bed elsewhere does not.  (-j2 is no yardstick here:
in a 400-grain test it gave results bitwise equal to -j1, and on the shared 2-core machine
a 2-thread run cost up to 10x the wall time of -j1.)

Every run is at ``nice -n 10``; MPI runs inside a private network namespace
(``benchmarks/mpi_launch.py``).  Prints one markdown table; ``--json`` stores every
number (each feature's runs, their timings and the comparisons).
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mpi_launch  # noqa: E402

# a case of mpi_scene.py, or one with an mpy option: suffix -> option
VARIANTS = {"_master_states": "--master-states", "_keep_remote": "--keep-remote-clumps"}
CASES = ("viscel", "capillary", "hertz_moment", "clumps", "clumps_grouped", "clumps_grouped_keep_remote",
         "moving_facets", "moving_facets_master_states", "timestepper", "discs_2d", "erase")
PERTURBATION_M = 1e-13   # [m] displacement of one grain in the yardstick run (~1e-11 of a grain size)
RUNS = (("serial -j1", 0, 1, ()), ("serial, one grain moved 1e-13 m", 0, 1, ("--perturb", PERTURBATION_M)),
        ("mpi -n 3", 3, 1, ()))
YARDSTICK = RUNS[1][0]
AGREE_FACTOR = 3.0   # MPI "agrees" when its distance to -j1 is within this factor of the yardstick's (or tiny)
RUN_TIMEOUT_S = 300  # [s] wall: the slowest feature run took 85 s at a load of 9; a deadlock is killed
TINY_OVER_D = 1e-9   # distances below this many grain sizes count as identical


def case_args(case, n, steps):
    base, options = case, []
    for suffix, option in VARIANTS.items():
        if base.endswith(suffix):
            base = base[:-len(suffix)]
            options.append(option)
    return ["--case", base, "--n", n, "--steps", steps, "--early", steps // 4] + options


def state_array(states, ids):
    """(len(ids), 6) array of [x y z vx vy vz], NaN rows for grains missing from ``states``."""
    out = np.full((len(ids), 6), np.nan)
    for k, i in enumerate(ids):
        s = states.get(str(i), states.get(i))
        if s is not None:
            out[k] = s
    return out


def outside_box(x, box, d):
    """Grains whose centre is outside the silo (by more than half a grain): through a wall."""
    w, depth, h = box
    tol = 0.5 * d
    bad = ((x[:, 0] < -tol) | (x[:, 0] > w + tol) | (x[:, 1] < -tol) | (x[:, 1] > depth + tol)
           | (x[:, 2] > h + tol))
    return int(np.sum(bad & np.isfinite(x[:, 0])))


def force_mean(res):
    """Mean vertical force on the facets [N] over the second half of the run."""
    f = np.array(res["force_series"])
    if not len(f):
        return float("nan")
    return float(f[len(f) // 2:, 4].mean())


def compare(ref, other):
    """Distances between two runs of one case: early and final positions (in grain
    sizes), bed height, kinetic measure sum v^2, mean facet force."""
    d = ref["grain_size"]
    ids = ref["grains"]
    out = {}
    for stage in ("early", "final"):
        a, b = state_array(ref[stage], ids), state_array(other[stage], ids)
        dx = np.linalg.norm(a[:, :3] - b[:, :3], axis=1) / d
        out[f"{stage}_missing"] = int(np.sum(np.isnan(b[:, 0])))
        ok = np.isfinite(dx)
        out[f"{stage}_rms_dx_over_d"] = float(np.sqrt(np.mean(dx[ok] ** 2))) if ok.any() else float("nan")
        out[f"{stage}_max_dx_over_d"] = float(dx[ok].max()) if ok.any() else float("nan")
    a, b = state_array(ref["final"], ids), state_array(other["final"], ids)
    out["mean_z_diff_over_d"] = float((np.nanmean(b[:, 2]) - np.nanmean(a[:, 2])) / d)
    va, vb = np.nansum(a[:, 3:] ** 2), np.nansum(b[:, 3:] ** 2)
    out["sum_v2_rel_diff"] = float(vb / va - 1) if va > 0 else float("nan")
    fa, fb = force_mean(ref), force_mean(other)
    out["facet_force_rel_diff"] = float(fb / fa - 1) if fa else float("nan")
    out["outside"] = outside_box(b[:, :3], ref["box"], d)
    out["final_time_diff_s"] = float(other["ranks"][0]["time"] - ref["ranks"][0]["time"])
    return out


def verdict(yard, mpi):
    """'agrees' / 'differs' / 'fails' from the comparisons (None: the run failed)."""
    if mpi is None:
        return "fails"
    if mpi["final_missing"] or mpi["outside"]:
        return "differs"
    for key in ("final_rms_dx_over_d", "early_rms_dx_over_d"):
        ref = yard[key] if yard is not None else 0.0
        if mpi[key] > max(AGREE_FACTOR * ref, TINY_OVER_D) and mpi[key] > 0.05:
            return "differs"
    if abs(mpi["mean_z_diff_over_d"]) > max(AGREE_FACTOR * abs(yard["mean_z_diff_over_d"]), 0.05):
        return "differs"
    return "agrees"


def first_error_line(text):
    """The most telling line of a failed run's output."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for key in ("Error", "error", "Segmentation", "Aborted", "terminate", "FATAL", "WARN"):
        hits = [ln for ln in lines if key in ln]
        if hits:
            return hits[-1][:300]
    return lines[-1][:300] if lines else ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--n", type=int, default=800)
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--json", help="write every number here")
    a = ap.parse_args()
    results = {}
    for case in a.cases:
        runs = {}
        for name, ranks, threads, extra in RUNS:
            r = mpi_launch.run_scene(ranks, threads, case_args(case, a.n, a.steps) + list(extra),
                                     timeout=RUN_TIMEOUT_S)
            runs[name] = r
            status = "ok" if "error" not in r else f"FAILED ({r['returncode']}): {first_error_line(r['error'])}"
            print(f"[{case}] {name}: {status}, {r['outer_wall_s']:.1f} s wall", flush=True)
        ref = runs["serial -j1"]
        cmp = {}
        for name in (YARDSTICK, "mpi -n 3"):
            ok = "error" not in ref and "error" not in runs[name]
            cmp[name] = compare(ref, runs[name]) if ok else None
        results[case] = dict(runs=runs, comparisons=cmp,
                             verdict=verdict(cmp[YARDSTICK], cmp["mpi -n 3"]) if "error" not in ref
                             else "serial run failed")
        if a.json:
            write_json(a, results)
    print(f"\n# YADE MPI feature check: {a.n} grains, {a.steps} steps, early = {a.steps // 4} steps; "
          f"nproc={os.cpu_count()}, load {os.getloadavg()[0]:.1f}")
    print("| case | run | early rms Δx/d | final rms Δx/d | final max Δx/d | Δ mean z / d | Δ Σv² | "
          "Δ facet force | missing | outside | verdict |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for case, res in results.items():
        for name in (YARDSTICK, "mpi -n 3"):
            c = res["comparisons"][name]
            if c is None:
                err = res["runs"][name].get("error") or res["runs"]["serial -j1"].get("error", "")
                print(f"| {case} | {name} | — | — | — | — | — | — | — | — | failed: "
                      f"{first_error_line(err)} |")
                continue
            v = res["verdict"] if name == "mpi -n 3" else ""
            print(f"| {case} | {name} | {c['early_rms_dx_over_d']:.2g} | {c['final_rms_dx_over_d']:.2g} | "
                  f"{c['final_max_dx_over_d']:.2g} | {c['mean_z_diff_over_d']:+.2g} | {c['sum_v2_rel_diff']:+.2g} | "
                  f"{c['facet_force_rel_diff']:+.2g} | {c['final_missing']} | {c['outside']} | {v} |")


def write_json(a, results):
    """Every number but the grain states (written after each case: a long run keeps what it did)."""
    slim = {case: dict(verdict=res["verdict"], comparisons=res["comparisons"],
                       runs={k: {kk: vv for kk, vv in r.items() if kk not in ("early", "final", "grains")}
                             for k, r in res["runs"].items()})
            for case, res in results.items()}
    tmp = a.json + ".tmp"
    with open(tmp, "w") as f:
        json.dump(dict(n=a.n, steps=a.steps, perturbation_m=PERTURBATION_M, cases=slim), f, indent=1)
    os.replace(tmp, a.json)


if __name__ == "__main__":
    main()
