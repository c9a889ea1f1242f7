"""soybean_silo figures: discharge curves (seed Figs. 7–8), wall pressure per band
against time and static vs discharge (Figs. 18–24), the static ring profile against
Janssen / EN 1991-4, MFI against time (Figs. 14–16), central-slice snapshots (Figs. 9–12).

:func:`draw` is the scenario interface's hook (:mod:`analysis.pipeline` calls it): it
draws the summary's base cases, recomputing their curves from the run records with
:func:`analysis.soybean_silo.curves`.  Each function takes ``cases`` as a list of
(case, curves) pairs, writes its data as CSV first and draws the PNG from that CSV only.
"""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis import io  # noqa: E402
from analysis import soybean_silo as A  # noqa: E402
from analysis.figures.common import finish_figure, save_png  # noqa: E402


def _name(tube: bool) -> str:
    return "tube" if tube else "no_tube"


def discharge_figure(cases, fig_dir):
    """Discharged mass [kg] against time since opening [s], one CSV per case."""
    csvs = []
    for c, cv in cases:
        path = os.path.join(fig_dir, f"discharge_{_name(c['tube'])}.csv")
        io.write_csv(path, {"t": cv["td"], "discharged_mass": cv["md"]}, {"t": "s", "discharged_mass": "kg"})
        csvs.append((c["tube"], path))
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for tube, path in csvs:
        d = io.read_csv(path)
        ax.plot(d["t"], d["discharged_mass"], label="with tube" if tube else "without tube")
    return [p for _, p in csvs] + [finish_figure(fig, ax, os.path.join(fig_dir, "discharge.png"),
                                                 xlabel="time since opening [s]", ylabel="discharged mass [kg]",
                                                 legend={}, layout=True)]


def pressure_time_figure(cases, fig_dir):
    """Wall pressure per band [Pa] against time since opening [s] (Figs. 18–19)."""
    out = []
    for c, cv in cases:
        cols = {"t": cv["t"]}
        units = {"t": "s"}
        for k in range(cv["P"].shape[1]):
            cols[f"P_band{k}"] = cv["P"][:, k]
            units[f"P_band{k}"] = "Pa"
        path = os.path.join(fig_dir, f"wall_pressure_time_{_name(c['tube'])}.csv")
        io.write_csv(path, cols, units)
        d = io.read_csv(path)
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for k, zc in enumerate(c["band_centres_m"]):
            ax.plot(d["t"], d[f"P_band{k}"], lw=0.8, label=f"H{k + 1} ({1e3 * zc:.0f} mm)")
        ax.axvline(0.0, color="k", lw=0.5, ls=":")
        out += [path, finish_figure(fig, ax, os.path.join(fig_dir, f"wall_pressure_time_{_name(c['tube'])}.png"),
                                    xlabel="time since opening [s]", ylabel="wall normal pressure [Pa]",
                                    title="with tube" if c["tube"] else "without tube",
                                    legend=dict(fontsize=7, ncol=2), layout=True)]
    return out


def pressure_band_figure(cases, fig_dir):
    """Static and maximal discharge pressure per band against height (Fig. 24)."""
    cols, units = {"band_centre": np.asarray(cases[0][0]["band_centres_m"])}, {"band_centre": "m"}
    for c, _ in cases:
        n = _name(c["tube"])
        cols[f"P_static_{n}"] = np.asarray(c["static_pressure_Pa"])
        cols[f"P_dynamic_max_{n}"] = np.asarray(c["dynamic_max_pressure_Pa"])
        units[f"P_static_{n}"] = units[f"P_dynamic_max_{n}"] = "Pa"
    path = os.path.join(fig_dir, "wall_pressure_bands.csv")
    io.write_csv(path, cols, units)
    d = io.read_csv(path)
    fig, ax = plt.subplots(figsize=(4.5, 4))
    for c, _ in cases:
        n = _name(c["tube"])
        lab = "with tube" if c["tube"] else "without tube"
        line, = ax.plot(d[f"P_static_{n}"], 1e3 * d["band_centre"], "o-", label=f"static, {lab}")
        ax.plot(d[f"P_dynamic_max_{n}"], 1e3 * d["band_centre"], "s--", color=line.get_color(),
                label=f"max. discharge, {lab}")
    return [path, finish_figure(fig, ax, os.path.join(fig_dir, "wall_pressure_bands.png"),
                                xlabel="wall normal pressure [Pa]", ylabel="band centre height [mm]",
                                legend=dict(fontsize=7), layout=True)]


def pressure_profile_figure(cases, fig_dir):
    """Static wall pressure ring by ring against height, with Janssen / EN 1991-4 (the
    cylinder: Janssen, EN's intermediate form and K γ z with K = 1.1(1 − sin 25°); the
    cone: EN's hopper filling pressure fed with each) — the external check of the static
    state."""
    out = []
    shown = (("janssen_K_EN", "Janssen (K_EN)", "-"), ("en_intermediate_K_EN", "EN 1991-4 intermediate (K_EN)", "--"),
             ("k_hydrostatic_K_EN", "K_EN γ z (no wall friction)", ":"), ("janssen_K_Jaky_grain", "Janssen (Jaky K)", "-."))
    for c, cv in cases:
        prof = cv.get("ring_profile")
        if not prof:
            continue
        n = _name(c["tube"])
        k = A.STATIC_MAX_SMOOTH_RINGS     # single rings under a coarse grain are noisy
        cols = {"z": prof["z"], "p_dem": prof["p"], "p_dem_running_mean": np.convolve(prof["p"], np.ones(k) / k, "same")}
        units = {"z": "m", "p_dem": "Pa", "p_dem_running_mean": "Pa"}
        for key, _, _ in shown:
            cols[key] = prof["theory"][key]
            units[key] = "Pa"
        path = os.path.join(fig_dir, f"wall_pressure_profile_{n}.csv")
        io.write_csv(path, cols, units)
        d = io.read_csv(path)
        fig, ax = plt.subplots(figsize=(4.8, 4.6))
        ax.plot(d["p_dem"], 1e3 * d["z"], ".", color="0.6", ms=3, label="DEM, static (rings)")
        ax.plot(d["p_dem_running_mean"], 1e3 * d["z"], "k-", lw=1.2, label=f"DEM, {k}-ring running mean")
        for key, lab, ls in shown:
            ax.plot(d[key], 1e3 * d["z"], ls, lw=1.0, label=lab)
        ax.axhline(1e3 * prof["transition"], color="grey", lw=0.6)
        out += [path, finish_figure(fig, ax, os.path.join(fig_dir, f"wall_pressure_profile_{n}.png"),
                                    xlabel="static wall normal pressure [Pa]", ylabel="height [mm]",
                                    title=("with tube" if c["tube"] else "without tube") + ": static state vs theory",
                                    legend=dict(fontsize=7), layout=True)]
    return out


def mfi_figure(cases, fig_dir):
    """MFI against time since opening (all heights, and per height) (Figs. 14–16)."""
    out = []
    for c, cv in cases:
        after = cv["ts"] >= -1e-9          # the discharge only (before it the bed is settling)
        cols = {"t": cv["ts"][after], "mfi": cv["mfi"][after]}
        units = {"t": "s", "mfi": "1"}
        for k, h in enumerate(cv["heights"]):
            cols[f"mfi_h{int(round(1e3 * h))}mm"] = cv["mfi_h"][after, k]
            units[f"mfi_h{int(round(1e3 * h))}mm"] = "1"
        path = os.path.join(fig_dir, f"mfi_time_{_name(c['tube'])}.csv")
        io.write_csv(path, cols, units)
        out.append(path)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for c, _ in cases:
        d = io.read_csv(os.path.join(fig_dir, f"mfi_time_{_name(c['tube'])}.csv"))
        ax.plot(d["t"], d["mfi"], "o-", ms=3, label="with tube" if c["tube"] else "without tube")
    ax.axhline(A.MFI_THRESHOLD, color="k", lw=0.8, ls="--", label=f"MFI = {A.MFI_THRESHOLD:g}")
    out.append(finish_figure(fig, ax, os.path.join(fig_dir, "mfi_time.png"), xlabel="time since opening [s]",
                             ylabel="MFI = v_wall / v_centre", legend=dict(fontsize=8), layout=True))
    return out


def flow_pattern_figure(cases, fig_dir, n_frames: int = 5):
    """Central-slice snapshots (Figs. 9–12): clumps coloured by their initial layer
    (top row) and by speed (bottom row) at ``n_frames`` times from the opening on."""
    out = []
    for c, cv in cases:
        ts, off = cv["ts"], cv["slice_offset"]
        k0 = int(np.searchsorted(ts, -1e-9))
        ks = np.unique(np.linspace(k0, len(ts) - 1, n_frames).round().astype(int)) if len(ts) > k0 else []
        cols = {k: [] for k in ("t", "x", "z", "layer", "speed")}
        for k in ks:
            sl = slice(off[k], off[k + 1])
            n = off[k + 1] - off[k]
            cols["t"].append(np.full(n, ts[k]))
            cols["x"].append(cv["slice_pos"][sl, 0])
            cols["z"].append(cv["slice_pos"][sl, 2])
            cols["layer"].append(cv["slice_layer"][sl])
            cols["speed"].append(np.linalg.norm(cv["slice_vel"][sl], axis=1))
        cols = {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}
        path = os.path.join(fig_dir, f"flow_pattern_{_name(c['tube'])}.csv")
        io.write_csv(path, cols, {"t": "s", "x": "m", "z": "m", "layer": "1", "speed": "m/s"})
        out.append(path)
        d = io.read_csv(path)
        times = np.unique(d["t"])
        if not len(times):
            continue
        D, H, Do, ang = cv["silo"]
        hh = 0.5 * (D - Do) * np.tan(np.radians(ang))
        wall_x = np.array([-Do / 2, -D / 2, -D / 2, np.nan, Do / 2, D / 2, D / 2])
        wall_z = np.array([0, hh, H, np.nan, 0, hh, H])
        if cv.get("tube"):
            dt_, zb = cv["tube"]
            wall_x = np.r_[wall_x, np.nan, -dt_ / 2, -dt_ / 2, np.nan, dt_ / 2, dt_ / 2]
            wall_z = np.r_[wall_z, np.nan, zb, H, np.nan, zb, H]
        fig, axes = plt.subplots(2, len(times), figsize=(2.0 * len(times), 6.4), squeeze=False)
        vmax = max(float(np.percentile(d["speed"], 98)), 1e-3) if len(d["speed"]) else 1.0
        for j, tj in enumerate(times):
            sel = d["t"] == tj
            for i, (val, cmap, vlim) in enumerate(((d["layer"] % 2, "coolwarm", (0, 1)),
                                                    (d["speed"], "viridis", (0, vmax)))):
                ax = axes[i, j]
                ax.plot(wall_x, wall_z, "k-", lw=0.8)
                sc = ax.scatter(d["x"][sel], d["z"][sel], c=val[sel], s=4, cmap=cmap, vmin=vlim[0], vmax=vlim[1])
                ax.set_aspect("equal")
                ax.set_xticks([])
                ax.set_title(f"t = {tj:.2f} s", fontsize=8) if i == 0 else None
                if j:
                    ax.set_yticks([])
        fig.colorbar(sc, ax=axes[1, :].tolist(), label="speed [m/s]", shrink=0.8)
        sector = float(c.get("sector_deg", 360.0))
        fig.suptitle(("with tube" if c["tube"] else "without tube") + ": layers (top), speed (bottom)"
                     + {360.0: "", 180.0: " (half silo: the y ≥ 0 half of the slice, mirrored about y = 0)",
                        90.0: " (quarter silo: the x ≥ 0 side of the y ≥ 0 half of the slice)"}[sector],
                     fontsize=9)
        out.append(save_png(fig, os.path.join(fig_dir, f"flow_pattern_{_name(c['tube'])}.png")))
    return out


def all_figures(cases, fig_dir) -> list:
    """Every figure of the (case, curves) pairs ``cases``."""
    out = []
    out += flow_pattern_figure(cases, fig_dir)
    out += discharge_figure(cases, fig_dir)
    out += pressure_time_figure(cases, fig_dir)
    out += pressure_band_figure(cases, fig_dir)
    out += pressure_profile_figure(cases, fig_dir)
    out += mfi_figure(cases, fig_dir)
    return out


def draw(fig_dir, runs, cases, summary) -> list:
    """The scenario's figures of the summary's base cases (``summary.numbers["cases"]``),
    their curves recomputed from the matching run records of ``runs``."""
    by_id = {r.state_id: r for r in runs}
    chosen = [(c, A.curves(by_id[c["state_id"]])) for c in summary.numbers["cases"] if c["state_id"] in by_id]
    if not chosen:
        return []
    os.makedirs(fig_dir, exist_ok=True)
    return all_figures(chosen, fig_dir)
