"""How many discs and how long a discharge the quick level of silo_bottoms_2d needs
(run on demand, results in docs/silo_bottoms_2d.md).

Runs one bottom at the quick level's run lengths with several disc counts (the
seed's 7:8 small:large mix kept), one YADE process at a time, and prints

* per count: flow rate (kg/s, grains/s), mean bottom pressure static and during
  discharge, arch events, CPU s, particle-steps/s;
* for the largest count: the flow rate measured on shorter discharge windows cut
  from the same run (what a shorter quick level would have measured).

    /usr/bin/python3 benchmarks/silo_bottoms_2d_quick_error.py --bottom flat \
        --counts 1250 2500 5000 --out results/benchmarks/silo_bottoms_2d_quick_error
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys


REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from analysis import discharge, io  # noqa: E402
from analysis import silo_bottoms_2d as A  # noqa: E402
from silolib.params import params_for_level  # noqa: E402


def split(n):
    """(n_small, n_large) in the seed's 3500:4000 ratio."""
    n_small = int(round(n * 3500 / 7500))
    return n_small, n - n_small


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--bottom", default="flat")
    ap.add_argument("--counts", nargs="+", type=int, default=[1250, 2500, 5000])
    ap.add_argument("--level", default="quick")
    ap.add_argument("--out", default=os.path.join(REPO, "results", "benchmarks", "silo_bottoms_2d_quick_error"))
    ap.add_argument("--windows", nargs="+", type=float, default=[0.25, 0.5, 1.0])
    a = ap.parse_args(argv)
    results = []
    for n in a.counts:
        ns, nl = split(n)
        row = {"bottom": a.bottom, "n_small": ns, "n_large": nl}
        p = params_for_level("silo_bottoms_2d", a.level, row)
        path = io.run_path(a.out, A.SCENARIO, p.state_id)
        if not io.is_complete(path, A.SCENARIO):
            cmd = ["nice", "-n", "5", os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x",
                   os.path.join(REPO, "yade_scripts", "silo_bottoms_2d.py"), "--level", a.level,
                   "--out", a.out] + sum((["--set", f"{k}={v}"] for k, v in row.items()), [])
            res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
            if res.returncode != 0:
                sys.exit(f"run failed: {res.stderr[-2000:]}")
        rec = io.read_run(path, scenario=A.SCENARIO)
        results.append((n, rec, A.analyze_run(rec)))
    print("| discs | flow rate [kg/s] | flow rate [grains/s] | mean p static [Pa] | mean p discharge [Pa] "
          "| arch events | discharged | CPU [s] | particle-steps/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n, _, r in results:
        print(f"| {n} | {r['mean_flow_rate_kg_per_s']:.4g} ± {r['mean_flow_rate_se_kg_per_s']:.2g} "
              f"| {r['mean_flow_rate_grains_per_s']:.4g} | {r['mean_bottom_pressure_static_Pa']:.4g} "
              f"| {r['mean_bottom_pressure_discharge_Pa']:.4g} | {r['n_arch_events']} "
              f"| {100 * r['discharged_fraction']:.0f} % | {r['cpu_time_s']:.0f} "
              f"| {r['particle_steps'] / r['cpu_time_s']:.3g} |")
    n, rec, r = results[-1]
    t_open = rec.attrs["outlet_open_time_s"]
    ex_t = rec.fields["exit_time"].data
    ex_m = rec.fields["exit_mass"].data
    print(f"\nflow rate of the {n}-disc run cut to shorter discharge windows "
          "(slope of m(t) over 10-100 % of the mass out by then):\n")
    print("| window [s] | flow rate [kg/s] | vs full window |")
    print("|---|---|---|")
    full = None
    for w in sorted(a.windows, reverse=True):
        sel = ex_t - t_open <= w
        tt, mm = discharge.cumulative_discharge(ex_t[sel], ex_m[sel], t_open)
        q = A.mean_flow_rate(tt, mm, float(rec.attrs["bed_mass_kg"])).rate_kg_per_s
        full = q if full is None else full
        print(f"| {w:g} | {q:.4g} | {100 * (q - full) / full:+.1f} % |")


if __name__ == "__main__":
    main()
