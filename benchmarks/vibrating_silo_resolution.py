"""Speed against error for vibrating_silo: the quick level's numerical choices, one at a time.

Runs the static quick case (D = 55 mm) with one setting changed at a time and compares
the Janssen ratio M_app/M per pour batch, the fitted M_s, the flow rate W and the regime
exponent with the quick baseline.  One YADE process at a time (nice 5).  Usage:

    /usr/bin/python3 benchmarks/vibrating_silo_resolution.py OUT_DIR [variant ...]

Variants: baseline, stiff (design overlap 2.5 % instead of 5 %: kn x4, dt / 2),
small_dt (time-step fraction 0.125; the quick level has 0.4), long_settle (0.4 s per batch
instead of 0.25 s), tall (4000 grains: column 3.2 W instead of 1.6 W), f20 / f20_stiff / f20_tall (20 Hz / 1.5 mm vibrating fill), f50 / f50_stiff (50 Hz / 3 mm).
The baseline, f20 and f50 runs are the quick table's rows: copy their run files into
OUT_DIR/<variant>/vibrating_silo/runs/ to reuse them (complete runs are skipped).  Results:
OUT_DIR/resolution.json and a table on stdout (copied into docs/vibrating_silo.md).
"""
import json
import os
import subprocess
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from analysis import io  # noqa: E402
from analysis import vibrating_silo as V  # noqa: E402

VARIANTS = {
    "baseline": [],
    "stiff": ["max_overlap_ratio=0.025"],
    "small_dt": ["timestep_fraction=0.125"],
    "tall": ["n_grains=4000", "n_pour_increments=10", "orifice_open_time_s=3.25"],
    "f20_tall": ["frequency_Hz=20", "amplitude_m=0.0015", "vibrate_during_fill=True", "n_grains=4000",
                 "n_pour_increments=10", "orifice_open_time_s=3.25"],
    "long_settle": ["pour_increment_time_s=0.4", "orifice_open_time_s=2.75"],
    "f20": ["frequency_Hz=20", "amplitude_m=0.0015", "vibrate_during_fill=True"],
    "f50": ["frequency_Hz=50", "amplitude_m=0.003"],
    "f50_stiff": ["frequency_Hz=50", "amplitude_m=0.003", "max_overlap_ratio=0.025"],
    "f20_stiff": ["frequency_Hz=20", "amplitude_m=0.0015", "vibrate_during_fill=True", "max_overlap_ratio=0.025"],
}


def run_variant(out, name):
    sets = []
    for s in VARIANTS[name]:
        sets += ["--set", s]
    d = os.path.join(out, name)
    t0 = time.time()
    subprocess.run(["nice", "-n", "5", os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n", "-x",
                    os.path.join(REPO, "yade_scripts", "vibrating_silo.py"), "--level", "quick", "--out", d] + sets,
                   check=True, cwd=REPO)
    path = [p for p in os.listdir(os.path.join(d, "vibrating_silo", "runs")) if p.endswith(".h5")][0]
    rec = io.read_run(os.path.join(d, "vibrating_silo", "runs", path), scenario="vibrating_silo")
    c = V.analyze_run(rec)
    M = np.asarray(c["pour_mass_kg"], float)
    Ma = np.asarray(c["pour_apparent_mass_kg"], float)     # None (not measured) -> NaN
    ok = np.isfinite(Ma)
    fit = V.fit_janssen(M[ok], Ma[ok])
    return dict(variant=name, sets=VARIANTS[name], wall_s=time.time() - t0, cpu_s=c["cpu_time_s"],
                ratio_per_batch=list(Ma / M),
                janssen_Ms_kg=fit.saturation_mass_kg, janssen_Ms_se_kg=fit.saturation_mass_se_kg,
                bottom_over_bed_before_open=c["apparent_over_bed_before_open"],
                flow_rate_kg_per_s=c["flow_rate_kg_per_s"], regime=c["regime"],
                regime_exponent=c["regime_exponent"], bulk_density=c["bulk_density_kg_m3"],
                wall_shear_rate_per_s=c["wall_shear_rate_per_s"])


def main():
    out = sys.argv[1]
    names = sys.argv[2:] or list(VARIANTS)
    path = os.path.join(out, "resolution.json")
    results = json.load(open(path)) if os.path.exists(path) else {}
    for n in names:
        results[n] = run_variant(out, n)
        io.write_json(path, io.json_safe(results))
    print(f"{'variant':12s} {'cpu s':>7s} {'M_app/M last':>12s} {'M_s g':>8s} {'W g/s':>7s} {'n':>6s} regime")
    def g(v, scale=1.0, fmt="8.2f"):
        return format(v * scale, fmt) if v is not None else "     inf"
    for n, r in io.json_safe(results).items():
        print(f"{n:12s} {r['cpu_s']:7.0f} {r['ratio_per_batch'][-1]:12.3f} {g(r['janssen_Ms_kg'], 1e3)} "
              f"{g(r['flow_rate_kg_per_s'], 1e3, '7.2f')} {g(r['regime_exponent'], 1, '6.2f')} {r['regime']}")


if __name__ == "__main__":
    main()
