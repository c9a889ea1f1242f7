"""Throughput benchmark: particle-steps/s per contact law at -j1 and -j2, bare YADE
engine list vs the package's (recorder, guard, outflow scan), every run from one
identical saved state, in a random order, --reps runs of each; prints the medians, the
spread and the overhead ratio.

    /usr/bin/python3 benchmarks/dem_throughput.py [--n 5000] [--steps 2000] [--reps 5] [--threads 1 2]

Run it on an otherwise idle machine; every number comes from this one run.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
LAUNCHER = os.path.join(os.path.dirname(HERE), "yade_scripts", "yade_noserver")


def yade_quickperformance(threads: int):
    """Run YADE's shipped performance check (``yade --quickperformance``, checkPerf.py)
    and return (bodies, mean iter/s) from its summary line, or None if it is missing."""
    import re
    try:
        # checkPerf.py writes <version>_j<N>.dat into its working folder: run it in a temporary one
        r = subprocess.run([LAUNCHER, "-n", f"-j{threads}", "--quickperformance"], capture_output=True, text=True,
                           timeout=900, cwd=tempfile.mkdtemp())
    except subprocess.TimeoutExpired:
        print(f"YADE --quickperformance -j{threads}: no result within 900 s")
        return None
    text = re.sub(r"\x1b\[[0-9;]*m", "", r.stdout + r.stderr)
    m = re.search(r"(\d+)\s+spheres,\s*calculation velocity=\s*([0-9.eE+-]+)\s*iter/sec", text)
    if not m:
        print(f"YADE --quickperformance -j{threads}: no summary line found (exit {r.returncode})")
        return None
    return int(m.group(1)), float(m.group(2))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--laws", nargs="+", default=["linear", "capillary", "hertz_mindlin", "hertz_mindlin_clumps"],
                    help="contact laws of the engine factory, and hertz_mindlin_clumps (soybean clumps: "
                         "particles are clumps of 4 spheres)")
    ap.add_argument("--reps", type=int, default=5, help="timed runs of each engine list (>= 1)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the random run order")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="YADE threads (-j) to measure")
    ap.add_argument("--json", help="also write every row (all runs) to this JSON file")
    ap.add_argument("--no-yade-reference", action="store_true",
                    help="skip YADE's own reference case (yade --quickperformance: 5000 ViscEl spheres)")
    a = ap.parse_args()
    rows = []
    for law in a.laws:
        for threads in a.threads:
            out = tempfile.mktemp(suffix=".json")
            r = subprocess.run([LAUNCHER, "-n", f"-j{threads}", "-x", os.path.join(HERE, "_throughput_scene.py"),
                                law, str(a.n), str(a.steps), out, str(a.reps), str(a.seed)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"{law} -j{threads} failed:\n{r.stderr[-2000:]}")
            with open(out) as f:
                rows.append(json.load(f))
            os.unlink(out)
    print(f"# DEM throughput, {a.n} particles (spheres; for hertz_mindlin_clumps 4-sphere clumps), "
          f"{a.steps} steps, nproc={os.cpu_count()}")
    print(f"# every run from one identical saved state; {a.reps} runs of each engine list in a random order "
          f"(seed {a.seed}); medians, [min–max] of wall s; overhead = median package / median bare − 1, "
          f"range = best/worst pairings; drift = wall s gained per position in the order")
    print("| law | -j | interactions | bare wall s | package wall s | bare particle-steps/s "
          "| package particle-steps/s | overhead (wall) | overhead range | drift bare / package "
          "| overhead (engine time) | Python hooks / engine time |")
    print("|---|---:|---:|---|---|---:|---:|---:|---|---|---:|---:|")
    for r in rows:
        b, p = r["bare"], r["package"]
        print(f"| {r['law']} | {r['threads']} | {r['n_interactions']} | {b['median_wall_s']:.3f} "
              f"[{b['min_wall_s']:.3f}–{b['max_wall_s']:.3f}] | {p['median_wall_s']:.3f} "
              f"[{p['min_wall_s']:.3f}–{p['max_wall_s']:.3f}] | {r['bare_particle_steps_per_s']:.3g} | "
              f"{r['package_particle_steps_per_s']:.3g} | {100 * r['overhead']:+.1f} % | "
              f"{100 * r['overhead_low']:+.1f} … {100 * r['overhead_high']:+.1f} % | "
              f"{b['drift_wall_s_per_run']:+.4f} / {p['drift_wall_s_per_run']:+.4f} s | "
              f"{100 * r['overhead_engine_time']:+.1f} % | {100 * r['python_hook_time_fraction']:.1f} % |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    if not a.no_yade_reference:
        for threads in (1, 2):
            ref = yade_quickperformance(threads)
            if ref is not None:
                n, ips = ref
                print(f"YADE's own --quickperformance (checkPerf.py: {n} ViscEl spheres in a facet box, -j{threads}): "
                      f"{ips:.4g} iter/s = {n * ips:.3g} particle-steps/s")
    if set(a.threads) >= {1, 2}:
        for law in a.laws:
            j1 = [r for r in rows if r["law"] == law and r["threads"] == 1][0]
            j2 = [r for r in rows if r["law"] == law and r["threads"] == 2][0]
            print(f"{law}: -j2/-j1 speed-up "
                  f"{j2['package_particle_steps_per_s'] / j1['package_particle_steps_per_s']:.2f}")

if __name__ == "__main__":
    main()
