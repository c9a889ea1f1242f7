"""pea_cohesion_test figures.  Each writes its data as CSV first and draws the PNG from
that CSV only (Agg backend, atomic writes).

* ``shear_curves``: τ and σ_n against the shear strain of every run.
* ``calibration_curve``: the Mohr–Coulomb points and lines of each surface tension, and
  c(γ) with its standard errors, the silo's target cohesions and Rumpf's γ.
"""
from __future__ import annotations

import os

import numpy as np

from analysis import io
from analysis import pea_cohesion_test as ct
from analysis.figures.common import pyplot, save_png


def shear_curves(out_dir, runs, cases):
    """CSV ``pea_cohesion_test_shear.csv`` (run, surface tension [N/m], normal stress target
    [Pa], strain, tau [Pa], sigma_n [Pa]), then the PNG (one colour per surface tension)."""
    by_id = {r.state_id: r for r in runs}
    cols = dict(run=[], surface_tension=[], normal_stress_target=[], strain=[], tau=[], sigma_n=[])
    for i, c in enumerate(cases):
        r = ct.shear_record(by_id[c["state_id"]])
        n = len(r["strain"])
        cols["run"] += [i] * n
        cols["surface_tension"] += [c["surface_tension_N_per_m"]] * n
        cols["normal_stress_target"] += [c["normal_stress_target_Pa"]] * n
        cols["strain"] += list(r["strain"]); cols["tau"] += list(r["tau"]); cols["sigma_n"] += list(r["sigma_n"])
    csv = os.path.join(out_dir, "pea_cohesion_test_shear.csv")
    io.write_csv(csv, cols, header_units=dict(surface_tension="N/m", normal_stress_target="Pa", tau="Pa",
                                              sigma_n="Pa"))
    d = io.read_csv(csv)
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    gammas = sorted(set(d["surface_tension"]))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    seen = set()
    for run in np.unique(d["run"]):
        sel = d["run"] == run
        g = float(d["surface_tension"][sel][0])
        col = colors[gammas.index(g) % len(colors)]
        ax1.plot(d["strain"][sel], d["tau"][sel], color=col, lw=0.8, label=None if g in seen else f"γ = {g:g} N/m")
        ax2.plot(d["strain"][sel], d["sigma_n"][sel], color=col, lw=0.8)
        seen.add(g)
    ax1.set_ylabel("shear stress τ = σ_xz [Pa]")
    ax2.set_ylabel("normal stress σ_n = −σ_zz [Pa]")
    for ax in (ax1, ax2):
        ax.set_xlabel("shear strain [1]")
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    return [csv, save_png(fig, os.path.join(out_dir, "pea_cohesion_test_shear.png"))]


def calibration_curve(out_dir, cases, summary):
    """CSV ``pea_cohesion_test_calibration.csv`` (surface tension [N/m], c [Pa], c_se [Pa],
    mu) and ``pea_cohesion_test_points.csv`` (surface tension, sigma_n, tau [Pa]), then
    the PNG: the Mohr–Coulomb envelopes and c(γ) with the silo's targets."""
    cal = summary["cohesion_calibration"]
    csv = os.path.join(out_dir, "pea_cohesion_test_calibration.csv")
    io.write_csv(csv, dict(surface_tension=cal["gamma_N_per_m"], c=cal["bulk_cohesion_Pa"],
                           c_se=cal["bulk_cohesion_se_Pa"], mu=cal["friction_coefficient"]),
                 header_units=dict(surface_tension="N/m", c="Pa", c_se="Pa"))
    pts = os.path.join(out_dir, "pea_cohesion_test_points.csv")
    io.write_csv(pts, dict(surface_tension=[c["surface_tension_N_per_m"] for c in cases],
                           sigma_n=[c["steady_normal_stress_Pa"] for c in cases],
                           tau=[c["steady_shear_stress_Pa"] for c in cases]),
                 header_units=dict(surface_tension="N/m", sigma_n="Pa", tau="Pa"))
    d, p = io.read_csv(csv), io.read_csv(pts)
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    gammas = sorted(set(p["surface_tension"]))
    for k, g in enumerate(gammas):
        sel = p["surface_tension"] == g
        col = colors[k % len(colors)]
        ax1.plot(p["sigma_n"][sel], p["tau"][sel], "o", color=col, label=f"γ = {g:g} N/m")
        j = np.nonzero(np.isclose(d["surface_tension"], g))[0]
        if j.size:
            s = np.linspace(0.0, max(p["sigma_n"][sel].max(), 1.0), 20)
            ax1.plot(s, d["c"][j[0]] + d["mu"][j[0]] * s, "-", color=col, lw=1)
    ax1.set_xlabel("normal stress σ_n [Pa]")
    ax1.set_ylabel("steady shear stress τ [Pa]")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    if d["surface_tension"].size:
        ax2.errorbar(d["surface_tension"], d["c"], yerr=d["c_se"], fmt="o-", label="DEM bulk cohesion c(γ)")
    for key, r in cal.get("rumpf", {}).items():
        ax2.axhline(r["target_cohesion_Pa"], color="0.7", lw=0.6)
        ax2.plot([r["gamma_N_per_m"]], [r["target_cohesion_Pa"]], "k*", ms=8,
                 label="Rumpf: (γ, the c it was meant to give)" if key == "1" else None)
    ax2.set_xlabel("surface tension γ [N/m]")
    ax2.set_ylabel("c [Pa]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return [csv, pts, save_png(fig, os.path.join(out_dir, "pea_cohesion_test_calibration.png"))]


def draw(fig_dir, runs, cases, summary):
    """All pea_cohesion_test figures; returns the written paths."""
    cases = sorted(cases, key=lambda c: (c["surface_tension_N_per_m"], c["normal_stress_target_Pa"], c["seed"]))
    return shear_curves(fig_dir, runs, cases) + calibration_curve(fig_dir, cases, summary.numbers
                                                                  if hasattr(summary, "numbers") else summary)
