"""Fill mode against the headline numbers of the soybean silo (quick level), on demand.

Compares complete quick-level runs that differ in ``fill_mode`` (pour: clumps poured
through the central inlet column; lattice: a heap-shaped lattice dropped at once) and
``tube``: settled heap angle, static band pressures P_ns, γ, MFI, flow rate W, CPU
time, with the run's machine load.  With ``--run`` it first runs the missing
combinations one after the other (``--level quick --set tube=… --set fill_mode=…``;
about 400-700 CPU s each at s = 3).  Usage::

    /usr/bin/python3 benchmarks/soybean_fill_mode.py --out /tmp/sb/fill \
        [--reuse DIR ...] [--run] [--tube both|no|yes] [--modes pour lattice]

Prints a Markdown table and writes ``OUT/soybean_silo/fill_mode.json``.
"""
import argparse
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from analysis import io  # noqa: E402
from analysis import soybean_silo as A  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def find_runs(dirs, level="quick"):
    """{(tube, fill_mode, s): record} of the complete runs of ``level`` under ``dirs``
    (runs made before the pour existed count as lattice fills); the last one found wins."""
    out = {}
    for d in dirs:
        for r in io.completed_runs(d, "soybean_silo"):
            if r.settings.get("level") != level:
                continue
            key = (bool(r.params["tube"]), r.params.get("fill_mode", "lattice"),
                   float(r.params["coarse_grain_factor"]))
            out[key] = r
    return out


def row(rec) -> dict:
    c = A.analyze_run(rec)
    a = rec.attrs
    return dict(tube=c["tube"], fill_mode=c["fill_mode"], tubular=c["tubular_filling"],
                s=c["coarse_grain_factor"], n_clumps=c["n_clumps"], heap=c["settled_heap_angle_deg"],
                p_ns=c["static_pressure_Pa"], p_ns_max=c["max_static_wall_pressure_Pa"],
                band_max=c["band_of_max_static"], gamma=c["overpressure_coefficient"],
                gamma_band=c["gamma_per_band"], mfi=c["mfi_mean"], W=c["flow_rate_kg_per_s"],
                T=c["discharge_time_s"], T_extrap=c["discharge_time_extrapolated"],
                fill_rate=c["pour_rate_achieved_kg_s"], fill_time=c["fill_time_s"],
                cpu=c["cpu_time_s"], wall=float(a["wall_time_s"]), steps=c["n_steps"],
                rate=c["particle_steps_per_s"], cores=int(a.get("host_cores", 0)),
                load=[round(x, 2) for x in a.get("load_average_start", [])] +
                     [round(x, 2) for x in a.get("load_average_end", [])][:1],
                state_id=rec.state_id)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="/tmp/soybean_fill")
    ap.add_argument("--reuse", nargs="*", default=[])
    ap.add_argument("--run", action="store_true", help="run the missing combinations (one at a time)")
    ap.add_argument("--tube", choices=("both", "no", "yes"), default="both")
    ap.add_argument("--modes", nargs="+", default=["pour", "lattice"], choices=("pour", "lattice"))
    ap.add_argument("--factor", type=float, default=3.0, help="coarse-graining factor of the runs")
    args = ap.parse_args(argv)
    dirs = [args.out] + list(args.reuse)
    tubes = {"both": (False, True), "no": (False,), "yes": (True,)}[args.tube]
    runs = find_runs(dirs)
    for tube in tubes:
        for mode in args.modes:
            if (tube, mode, args.factor) in runs or not args.run:
                continue
            cmd = ["nice", "-n", "10", "/usr/bin/python3", os.path.join(REPO, "yade_scripts", "yade_noserver"),
                   "-n", "-x", os.path.join(REPO, "yade_scripts", "soybean_silo.py"), "--level", "quick",
                   "--out", args.out, "--set", f"tube={tube}", "--set", f"fill_mode={mode}",
                   "--set", f"coarse_grain_factor={args.factor}"]
            subprocess.run(cmd, cwd=REPO, check=True)
            runs = find_runs(dirs)
    rows = [row(runs[k]) for k in sorted(runs) if k[0] in tubes and k[1] in args.modes and k[2] == args.factor]
    if not rows:
        sys.exit("no runs")
    print("| setting | clumps | heap angle [deg] | P_ns H1…H6 [Pa] | P_ns max [Pa] | γ | MFI | W [kg/s] | "
          "fill [s] at [kg/s] | CPU s | wall s | nproc, load (start, end) |")
    print("|" + "---|" * 12)
    for m in rows:
        name = f"{'tube' if m['tube'] else 'no tube'}, {m['fill_mode']}" + (" into the tube" if m["tubular"] else "")
        fill = f"{m['fill_time']:.2f} at {m['fill_rate']:.2f}" if m["fill_mode"] == "pour" else "—"
        load = ", ".join(f"{x:.1f}" for x in m["load"]) if m["load"] else "n/a"
        print(f"| {name} | {m['n_clumps']} | {m['heap']:.1f} | {', '.join(f'{x:.0f}' for x in m['p_ns'])} | "
              f"{m['p_ns_max']:.0f} (H{m['band_max'] + 1}) | {m['gamma']:.3f} | {m['mfi']:.3f} | {m['W']:.3f} | "
              f"{fill} | {m['cpu']:.0f} | {m['wall']:.0f} | {m['cores']}, {load} |")
    out = os.path.join(args.out, "soybean_silo", "fill_mode.json")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    io.write_json(out, io.json_safe(dict(rows=rows)))


if __name__ == "__main__":
    main()
