"""Projected time-to-result of each scenario's full level on 1 node x 32 cores (OpenMP
threads, or 32 rows side by side) and on N nodes with YADE's MPI (``yade.mpy``): the
arithmetic behind the projection table of docs/SCALING.md, every input stated here.

    /usr/bin/python3 benchmarks/mpi_projection.py [--threads-json FILE]

Inputs (``--threads-json``, the output of ``mpi_scaling.py threads``, only prints the
-j2/-j1 ratios measured on this machine beside them):

* full-level work and serial throughput: docs/soybean_silo.md (2.6e10 clump-steps at
  0.43–1.1e5 clump-steps/s), docs/silo_bottoms_2d.md (6.6e10 particle-steps at 1.0e6/s),
  docs/vibrating_silo.md (7.6e10–1.6e11 particle-steps at 5.0–6.3e5/s);
* OpenMP: the -j2/-j1 speed-up S2 measured on this quiet 2-core machine by
  ``benchmarks/threads.py --reps 3`` (2026-12-17, medians: clumps 1.71, ViscEl discs 1.55,
  moving-facet spheres 1.59; docs/SCALING.md), extrapolated with Amdahl's law: the parallel fraction
  p = 2 (1 − 1/S2) from the two points, S(T) = 1 / ((1 − p) + p / T);
* MPI: time per step T(P) = T1 (1 + g) / P + t0, T1 = serial time per step (particles /
  throughput), P workers (ranks − 1: mpy's rank 0 holds only the walls), g the work
  duplicated at subdomain boundaries, t0 the fixed exchange cost per step; P is capped so
  that every worker keeps ``MIN_PER_WORKER`` particles (below that g and t0 dominate).
"""
import argparse
import json

# name: (particle-steps of the full level (low, high), serial particle-steps per CPU s (low, high),
#        mean particles per step, scene supported by mpy 2023.02a?, OpenMP S2 (quiet machine), source)
FULL_LEVELS = {
    "soybean_silo (one case)": ((2.6e10, 2.6e10), (0.43e5, 1.1e5), 5.8e4, False, 1.71,
                                "docs/soybean_silo.md: 2.6e10 clump-steps; S2 of its clumps, benchmarks/threads.py"),
    "silo_bottoms_2d (one bottom, 100 s)": ((6.6e10, 6.6e10), (1.0e6, 1.0e6), 7500, True, 1.55,
                                            "docs/silo_bottoms_2d.md: 7500 x 100 s / 1.135e-5 s; S2 of its discs"),
    "vibrating_silo (one row)": ((7.6e10, 1.6e11), (5.0e5, 6.3e5), 3.5e4, False, 1.59,
                                 "docs/vibrating_silo.md: 7.6e10-1.6e11 particle-steps; S2 of its moving-facet scene"),
}
CORES_PER_NODE = 32
MIN_PER_WORKER = 1000      # particles per MPI worker kept at least (the measured duplication was at 1250)
DUPLICATION = 0.10         # g: extra work at subdomain boundaries (measured +8.6 % interactions, 2 workers, 1250 discs each)
# t0 per step [s]: 0.3 ms from YADE's own 2018 data (examples/mpi/collect.dat: 4 ranks, 300 spheres,
# 0.32 ms per step against 0.19 ms serial) .. 1.4 ms, the median CPU per step of mpy's master
# (which holds only walls: its CPU is the exchange alone) in our -n 3 runs (0.74-1.37 ms; 0.40 ms at -n 2)
T0_S = (3e-4, 1.4e-3)
NODES = (1, 2, 4, 8)


def amdahl(s2, threads):
    """Speed-up at ``threads`` threads from the 2-thread speed-up ``s2`` (Amdahl)."""
    p = min(max(2.0 * (1.0 - 1.0 / s2), 0.0), 1.0)
    return 1.0 / ((1.0 - p) + p / threads)


def mpi_time(work, rate, n_mean, nodes, t0):
    """(time-to-result [s], workers used) of ``work`` particle-steps at serial ``rate`` on
    ``nodes`` nodes of ``CORES_PER_NODE`` MPI ranks, by the model of the module docstring."""
    steps = work / n_mean
    t1 = n_mean / rate
    workers = max(1, min(nodes * CORES_PER_NODE - 1, int(n_mean // MIN_PER_WORKER)))
    return steps * (t1 * (1 + DUPLICATION) / workers + t0), workers


def hours(s):
    return s / 3600.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads-json", help="mpi_scaling.py threads --json output: the measured S2 on this machine")
    a = ap.parse_args()
    t0 = T0_S
    if a.threads_json:
        with open(a.threads_json) as f:
            th = json.load(f)
        for scen, r in th["scenarios"].items():
            if r.get("speedup_j2_median"):
                print(f"measured here, {scen}: -j2/-j1 = {r['speedup_j2_median']:.2f} (medians), "
                      f"{r['speedup_j2_best']:.2f} (best runs), load {r['j1']['load_average']['median']:.1f}")
    print(f"\n| full level | serial CPU-h | 1 node, {CORES_PER_NODE} threads (Amdahl from S2) | "
          + " | ".join(f"MPI {n} node{'s' if n > 1 else ''}" for n in NODES) + " |")
    print("|---|---|---|" + "---|" * len(NODES))
    for name, (work, rate, n_mean, supported, s2, src) in FULL_LEVELS.items():
        serial = (work[0] / rate[1], work[1] / rate[0])
        s32 = amdahl(s2, CORES_PER_NODE)
        cells = []
        for nodes in NODES:
            lo, w = mpi_time(work[0], rate[1], n_mean, nodes, t0[0])
            hi, _ = mpi_time(work[1], rate[0], n_mean, nodes, t0[1])
            cell = f"{hours(lo):.2g}–{hours(hi):.2g} h ({w} workers)"
            cells.append(cell if supported else f"not with mpy 2023.02a (if fixed: {cell})")
        print(f"| {name} | {hours(serial[0]):.3g}–{hours(serial[1]):.3g} | "
              f"{hours(serial[0] / s32):.3g}–{hours(serial[1] / s32):.3g} h (S32 = {s32:.2f}, S2 = {s2}) | "
              + " | ".join(cells) + " |")
    print(f"\nassumptions: g = {DUPLICATION}, t0 = {t0[0] * 1e3:.2f}–{t0[1] * 1e3:.2f} ms per step, "
          f"at least {MIN_PER_WORKER} particles per worker, {CORES_PER_NODE} ranks per node (rank 0 = walls only), "
          "inter-node latency neglected against t0; sources: " + "; ".join(v[-1] for v in FULL_LEVELS.values()))


if __name__ == "__main__":
    main()
