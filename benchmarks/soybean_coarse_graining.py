"""Speed against error of coarse-graining in the soybean silo (no tube), on demand.

For each coarse-graining factor s (clump size × s, same material, same 13.7 kg, same
silo) it runs — or reuses, if the run file is complete — the quick-level scene
(``--level quick --set coarse_grain_factor=s``) and compares the headline numbers over
the discharge window that every run covers:

* γ = max band P_nd / max band P_ns,
* the mass flow rate W and the discharge time it implies (extrapolated, and rescaled
  to the seed's grains with Beverloo's empty-annulus correction),
* the mean MFI after the start-up (t > 0.2 s),
* the cost: CPU s, clump-steps per CPU s, steps.

Errors are against the finest s run.  Usage (one YADE process at a time)::

    /usr/bin/python3 benchmarks/soybean_coarse_graining.py --out /tmp/sb/study \
        --factors 3.0 2.5 [--reuse DIR ...] [--no-run]

``--reuse`` adds run folders (``DIR/soybean_silo/runs``) searched for complete runs
(e.g. the quick level's own results).  Prints a Markdown table and writes
``OUT/soybean_silo/coarse_graining.json``.
"""
import argparse
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from analysis import discharge, io  # noqa: E402
from analysis import soybean_silo as A  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def find_run(dirs, s, tube=False, fill_mode="pour"):
    """A complete quick-level run of coarse-graining factor ``s`` (runs made before the
    pour existed have no ``fill_mode`` and count as lattice fills)."""
    for d in dirs:
        for r in io.completed_runs(d, "soybean_silo"):
            if (abs(r.params["coarse_grain_factor"] - s) < 1e-9 and bool(r.params["tube"]) == tube
                    and r.params.get("fill_mode", "lattice") == fill_mode
                    and r.settings.get("level") == "quick"):
                return r
    return None


def metrics(rec, window_s):
    """Headline numbers of one run over the first ``window_s`` s of its discharge."""
    c = A.analyze_run(rec)
    cv = A.curves(rec)
    t_open = float(rec.attrs["outlet_open_time_s"])
    P = rec.series("wall_pressure")
    p_nd = A.dynamic_max_pressure(rec.time, P, t_open, t_open + window_s)
    gamma = A.overpressure_coefficient(np.asarray(c["static_pressure_Pa"]), p_nd).gamma
    td, md = cv["td"], cv["md"]
    keep = td <= window_s
    W = discharge.mass_flow_rate(td[keep], md[keep], float(md[keep][-1]), window=(0.3, 1.0)).rate_kg_per_s
    T = A.DISCHARGE_FRACTION * c["bed_mass_kg"] / W
    d_eq = c["clump_equivalent_diameter_m"]
    T1 = A.beverloo_time_to_grain_size(T, rec.params["outlet_diameter_m"], d_eq, d_eq / c["coarse_grain_factor"],
                                       k=A.BEVERLOO_K)
    ok = (cv["ts"] > A.MFI_STARTUP_S) & (cv["ts"] <= window_s) & np.isfinite(cv["mfi"])
    mfi = float(np.mean(cv["mfi"][ok])) if ok.any() else float("nan")
    return dict(s=c["coarse_grain_factor"], n_clumps=c["n_clumps"], gamma=gamma, W=W, T=T, T_seed=T1,
                mfi=mfi, p_ns_max=c["max_static_wall_pressure_Pa"], band_max=c["band_of_max_static"],
                heap=c["settled_heap_angle_deg"], cpu=c["cpu_time_s"], steps=c["n_steps"],
                rate=c["particle_steps_per_s"], dt=c["timestep_s"])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="/tmp/soybean_study")
    ap.add_argument("--factors", type=float, nargs="+", default=[3.0, 2.5])
    ap.add_argument("--reuse", nargs="*", default=[])
    ap.add_argument("--no-run", action="store_true")
    ap.add_argument("--fill-mode", choices=("pour", "lattice"), default="pour")
    args = ap.parse_args(argv)
    dirs = [args.out] + list(args.reuse)
    recs = []
    for s in args.factors:
        r = find_run(dirs, s, fill_mode=args.fill_mode)
        if r is None and not args.no_run:
            cmd = ["nice", "-n", "5", "/usr/bin/python3", os.path.join(REPO, "yade_scripts", "yade_noserver"), "-n",
                   "-x", os.path.join(REPO, "yade_scripts", "soybean_silo.py"), "--level", "quick",
                   "--out", args.out, "--set", "tube=False", "--set", f"coarse_grain_factor={s}",
                   "--set", f"fill_mode={args.fill_mode}"]
            subprocess.run(cmd, cwd=REPO, check=True)
            r = find_run(dirs, s, fill_mode=args.fill_mode)
        if r is None:
            print(f"s = {s}: no complete run", file=sys.stderr)
            continue
        recs.append(r)
    if not recs:
        sys.exit("no runs")
    window = min(float(r.time[-1] - r.attrs["outlet_open_time_s"]) for r in recs)
    rows = sorted((metrics(r, window) for r in recs), key=lambda m: m["s"])
    ref = rows[0]
    print(f"common discharge window: {window:.3f} s; reference: s = {ref['s']:g}\n")
    print("| s | clumps | CPU s | clump-steps/s | dt [s] | γ | err γ | W [kg/s] | T95 extrap. [s] | "
          "T95 Beverloo→seed grains [s] | err T_seed | MFI | err MFI | P_ns max [Pa] | heap [deg] |")
    print("|" + "---|" * 15)
    for m in rows:
        def rel(k, m=m):
            return "ref" if m is ref else "%+.1f %%" % (100 * (m[k] / ref[k] - 1))

        def diff(k, m=m):
            return "ref" if m is ref else "%+.3f" % (m[k] - ref[k])
        print(f"| {m['s']:g} | {m['n_clumps']} | {m['cpu']:.0f} | {m['rate']:.3g} | {m['dt']:.2e} | "
              f"{m['gamma']:.3f} | {diff('gamma')} | {m['W']:.3f} | "
              f"{m['T']:.2f} | {m['T_seed']:.2f} | {rel('T_seed')} | {m['mfi']:.3f} | "
              f"{diff('mfi')} | {m['p_ns_max']:.0f} | {m['heap']:.1f} |")
    out = os.path.join(args.out, "soybean_silo", "coarse_graining.json")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    io.write_json(out, io.json_safe(dict(window_s=window, rows=rows)))


if __name__ == "__main__":
    main()
