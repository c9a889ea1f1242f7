#!/usr/bin/python3
"""Speed-against-error studies of the pea silo (run on demand; results in docs/pea_silo.md).

Usage::

    /usr/bin/python3 benchmarks/pea_speed_error.py STUDY [--out DIR] [--level quick]

STUDY is one of the keys of ``STUDIES`` (a list of ``--set`` variants run one after
the other — one YADE process at a time, ``nice -n 5``).  Each run's headline numbers
(T_d at 99 % of the bed mass, h-based T, flow rate, α, λ, CPU s, particle-steps/s)
are appended to ``DIR/pea_silo/benchmarks/STUDY.csv``; runs whose file is already
complete are not repeated (the state id is the physics).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)

from analysis import io  # noqa: E402
from analysis import pea_silo  # noqa: E402

WET = dict(bed_height_m=0.23)
FULL_NUMERICS = dict(timestep_fraction=0.2, young_modulus_Pa=1e7)

#: The studies behind docs/pea_silo.md (all run with ``--level quick`` run lengths;
#: physics overrides as listed — the quick level itself uses fraction 0.4, E = 3e6 Pa).
STUDIES = {
    # depth at the full-level numerics: ~2, 4, 6 grain diameters
    "depth": [dict(silo_depth_m=v, **FULL_NUMERICS) for v in (0.016, 0.03, 0.045)],
    # can one friction coefficient calibrate T_d?  (measured: no)
    "friction_wall": [dict(friction_wall=v) for v in (0.25, 0.5, 0.8)],
    "friction_grain": [dict(friction_grain=v, **FULL_NUMERICS) for v in (0.3, 0.6, 1.0)],
    # the other reading of Fig. 1 (H4 = half-width)
    "width": [dict(silo_width_m=0.146, **FULL_NUMERICS)],
    # numerics: time-step fraction and stiffness (reference: fraction 0.1, E = 1e7 Pa)
    "numerics": [dict(timestep_fraction=f, young_modulus_Pa=1e7) for f in (0.1, 0.2, 0.4)]
                + [dict(timestep_fraction=0.2, young_modulus_Pa=e) for e in (3e6, 3e7)],
    # numerics of a wet case: c = 0.1 c_max at the full-level settings (quick is in the table)
    "numerics_wet": [dict(cohesion_over_cmax=0.1, seed=1, **WET, **FULL_NUMERICS)],
    # where the wet outflow turns into an immediate arch
    "threshold": [dict(cohesion_over_cmax=c, seed=s, **WET) for c in (0.11, 0.125) for s in (1, 2, 3)]
                 + [dict(cohesion_over_cmax=c, seed=1, **WET) for c in (0.15, 0.2)],
}


def run_variant(overrides: dict, out: str, level: str) -> int:
    cmd = ["nice", "-n", "5", os.path.join(HERE, "yade_scripts", "yade_noserver"), "-n", "-x",
           os.path.join(HERE, "yade_scripts", "pea_silo.py"), "--level", level, "--out", out]
    for k, v in overrides.items():
        cmd += ["--set", f"{k}={v}"]
    print(" ".join(cmd), flush=True)
    return subprocess.run(cmd, cwd=HERE).returncode


def run_table(out_root: str) -> list:
    """Flat rows (scalars only; None as NaN) of ``pea_silo.analyze_run`` for every
    completed pea_silo run under ``out_root``."""
    rows = []
    for rec in io.completed_runs(out_root, pea_silo.SCENARIO):
        r = pea_silo.analyze_run(rec)
        rows.append({k: (np.nan if v is None else v) for k, v in r.items()
                     if isinstance(v, (int, float, bool, str)) or v is None})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("study", choices=sorted(STUDIES))
    ap.add_argument("--out", default=os.path.join(HERE, "results", "pea_benchmarks"))
    ap.add_argument("--level", default="quick")
    a = ap.parse_args(argv)
    for ov in STUDIES[a.study]:
        rc = run_variant(ov, a.out, a.level)
        if rc != 0:
            print(f"variant {ov} failed with status {rc}", flush=True)
    rows = run_table(a.out)
    rows = [r for r in rows if r.get("level") == a.level]
    dest = os.path.join(io.scenario_dir(a.out, pea_silo.SCENARIO), "benchmarks", f"{a.study}.csv")
    os.makedirs(os.path.dirname(dest), exist_ok=True)
    keys = [k for k in (rows[0] if rows else {}) if not any(isinstance(r.get(k), str) for r in rows)]
    io.write_csv(dest, {k: [r[k] for r in rows] for k in keys})
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
