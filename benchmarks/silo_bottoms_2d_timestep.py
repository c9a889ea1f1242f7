"""Speed against error of silo_bottoms_2d's time step (run on demand, results in
docs/silo_bottoms_2d.md).

Runs the chosen level for each bottom at the production step (timestep_fraction of
sqrt(m_min/kn_wall)) and at a reference step (default: the seed's 5.2711e-6 s), one
YADE process at a time, and prints a markdown table of flow rate, mean bottom
pressure (static and during discharge) and cost, with the differences.

    /usr/bin/python3 benchmarks/silo_bottoms_2d_timestep.py --level quick \
        --bottoms flat double --out results/benchmarks/silo_bottoms_2d_timestep \
        [--reference-step 5.2711e-6] [--production DIR]

``--production DIR``: take the production-step runs from an existing output root
(e.g. the quick level's ``results``) instead of running them again.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from analysis import io  # noqa: E402
from analysis import silo_bottoms_2d as A  # noqa: E402
from silolib.params import params_for_level  # noqa: E402

SEED_STEP_S = A.SEED_TIMESTEP_S   # seed 002, Table 1


def run(level, out, sets):
    cmd = ["nice", "-n", "5", os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(REPO, "yade_scripts", "silo_bottoms_2d.py"), "--level", level, "--out", out]
    for s in sets:
        cmd += ["--set", s]
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")


def find(out, params):
    path = io.run_path(out, A.SCENARIO, params.state_id)
    return A.analyze_run(io.read_run(path, scenario=A.SCENARIO)) if io.is_complete(path, A.SCENARIO) else None


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--level", default="quick")
    ap.add_argument("--bottoms", nargs="+", default=["flat", "hopper", "double"])
    ap.add_argument("--out", default=os.path.join(REPO, "results", "benchmarks", "silo_bottoms_2d_timestep"))
    ap.add_argument("--production", default=None)
    ap.add_argument("--reference-step", type=float, default=SEED_STEP_S)
    a = ap.parse_args(argv)
    rows = []
    for b in a.bottoms:
        prod = params_for_level("silo_bottoms_2d", a.level, {"bottom": b})
        ref = params_for_level("silo_bottoms_2d", a.level, {"bottom": b, "timestep_s": a.reference_step})
        prod_root = a.production or a.out
        if find(prod_root, prod) is None:
            run(a.level, prod_root, [f"bottom={b}"])
        if find(a.out, ref) is None:
            run(a.level, a.out, [f"bottom={b}", f"timestep_s={a.reference_step}"])
        rp, rr = find(prod_root, prod), find(a.out, ref)
        rows.append((b, rp, rr))
    print("| bottom | Δt [s] | flow rate [kg/s] | flow rate [grains/s] | mean p static [Pa] | "
          "mean p discharge [Pa] | max p discharge [Pa] | arch events | CPU [s] | particle-steps/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for b, rp, rr in rows:
        for r in (rp, rr):
            print(f"| {b} | {r['timestep_s']:.4g} | {r['mean_flow_rate_kg_per_s']:.4g} ± {r['mean_flow_rate_se_kg_per_s']:.2g} "
                  f"| {r['mean_flow_rate_grains_per_s']:.4g} | {r['mean_bottom_pressure_static_Pa']:.4g} "
                  f"| {r['mean_bottom_pressure_discharge_Pa']:.4g} | {r['max_bottom_pressure_Pa']:.4g} "
                  f"| {r['n_arch_events']} | {r['cpu_time_s']:.0f} | {r['particle_steps'] / r['cpu_time_s']:.3g} |")
        d = lambda k: 100 * (rp[k] - rr[k]) / rr[k]  # noqa: E731
        print(f"| {b}: production − reference | | {d('mean_flow_rate_kg_per_s'):+.1f} % | | "
              f"{d('mean_bottom_pressure_static_Pa'):+.1f} % | {d('mean_bottom_pressure_discharge_Pa'):+.1f} % | "
              f"{d('max_bottom_pressure_Pa'):+.1f} % | | {rr['cpu_time_s'] / rp['cpu_time_s']:.2f}× cost at ref | |")


if __name__ == "__main__":
    main()
