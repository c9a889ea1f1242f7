"""pea_silo figures.  Each function writes the plotted data as CSV first
(:func:`analysis.io.write_csv`) and draws the PNG from that CSV only (Agg backend,
temporary name + ``os.replace``).  Curves are recomputed from the run records with
the pure functions of :mod:`analysis.pea_silo`; paper points come from its ``PAPER``.

* ``height_panels``: h(t*)/h_bed with the fitted fractional-oscillator curves, one
  panel per cohesion c/c_max (as the paper's Fig. 3 a–d), t* = t/T with T the
  run's emptying time (T_d, or the fitted T for blocked / truncated records).
* ``discharged_mass``: m(t) of every run.
* ``alpha_lambda_table``: fitted α, λ and T against c/c_max (mean ± std over seeds)
  next to the paper's end points.
* ``readings_heights``: the dry case under every reading of the paper's ambiguities
  (bed datum, gate): h(t)/h(0) as a camera sees it (free surface) and h ∝ M.
* ``early_warning_study`` (the ``early_warning`` study, :func:`draw_study`): every wet
  run's outcome and emptying time against c/c_max, and the scores of the fitted rule and
  of the flow-rate-drop baseline with their thresholds, training and held-out seeds apart.

The Fig. 3 analogue and the α, λ table show the level's own runs (no reading or box
variant); the variants have their own figure and report rows.
"""
from __future__ import annotations

import os

import numpy as np

from analysis import io
from analysis import pea_silo as ps
from analysis.figures.common import finish_figure, pyplot, save_png

#: the paper's panels (seed 000, Fig. 3 a–d): dry, its two intermediate cases, c_max
PANEL_CASES = (0.0,) + tuple(c for c, _ in ps.PAPER_WET_CASES) + (ps.C_MAX,)


def _curves(runs, cases):
    """(case, curves) pairs ordered as summary.json's cases (c/c_max, seed); the curves
    (t, m, h on the fit's grid) recomputed from each case's run record."""
    by_id = {r.state_id: r for r in runs}
    order = sorted(cases, key=lambda c: (c["c_over_cmax"], c["seed"]))
    out = []
    for c in order:
        rec = ps.height_record(by_id[c["state_id"]])
        out.append((c, dict(t=rec["t"], m=rec["m"], h=rec["h"])))
    return out




def height_panels(out_dir, pairs):
    """Fig. 3 analogue: CSV ``pea_silo_height.csv`` (long format: panel c/c_max, run,
    kind 0 = DEM data / 1 = fit, blocked 1 = the run arched, t_star, h_over_h_bed), then
    the PNG.  A panel whose runs arched says so: their bed stays at h_bed (a flat line at
    1) and t* is read against the record's end, not an emptying time."""
    cols = dict(c_over_cmax=[], run=[], kind=[], blocked=[], t_star=[], h_over_h_bed=[])

    def add(c, i, kind, ts, hs):
        for tt, hh in zip(ts, hs):
            cols["c_over_cmax"].append(c["c_over_cmax"]); cols["run"].append(i)
            cols["kind"].append(kind); cols["blocked"].append(int(bool(c["blocked"])))
            cols["t_star"].append(tt); cols["h_over_h_bed"].append(hh)

    for i, (c, a) in enumerate(pairs):
        h0 = a["h"][0] if len(a["h"]) else 1.0
        T = c["fit_T_s"] if c.get("fit_T_s") is not None and c["fit_T_s"] > 0 else a["t"][-1]
        add(c, i, 0, a["t"] / T, a["h"] / h0)
        curve = ps.fitted_curve(c["alpha"], c["lam"], c["record"],
                                (c["fit_h_bed_m"] or h0) / h0, (c["fit_h_plateau_m"] or 0.0) / h0)
        if curve is not None:
            add(c, i, 1, *curve)
    csv = os.path.join(out_dir, "pea_silo_height.csv")
    io.write_csv(csv, cols)
    d = io.read_csv(csv)
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(9, 7), sharex=True, sharey=True)
    for ax, c_rel, letter in zip(axes.ravel(), PANEL_CASES, "abcd"):
        sel = np.isclose(d["c_over_cmax"], c_rel)
        for run in np.unique(d["run"][sel]):
            r = sel & (d["run"] == run)
            data = r & (d["kind"] == 0)
            fit = r & (d["kind"] == 1)
            line, = ax.plot(d["t_star"][data], d["h_over_h_bed"][data], ".", ms=2, alpha=0.6)
            ax.plot(d["t_star"][fit], d["h_over_h_bed"][fit], "-", color=line.get_color(), lw=1.2)
        ax.set_title(f"({letter}) c = {c_rel:g} c_max", fontsize=10)
        runs = np.unique(d["run"][sel])
        n_blocked = sum(bool(d["blocked"][sel & (d["run"] == run)][0]) for run in runs)
        if not runs.size:
            ax.text(0.5, 0.5, "no run at this cohesion", transform=ax.transAxes, ha="center",
                    va="center", fontsize=9, color="0.4")
        elif n_blocked:
            ax.text(0.5, 0.42, f"{n_blocked} of {runs.size} run(s) blocked:\n"
                    "h stops where the arch formed\n(1 = arched before any outflow);\nt* = t / end of record",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8,
                    bbox=dict(boxstyle="round", fc="white", ec="0.6", alpha=0.9))
        ax.set_xlim(0, 1.05)
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t* = t / T")
    for ax in axes[:, 0]:
        ax.set_ylabel("h / h_bed")
    fig.suptitle("bed height (dots: DEM, lines: fitted fractional oscillator)", fontsize=10)
    fig.tight_layout()
    return [csv, save_png(fig, os.path.join(out_dir, "pea_silo_height.png"))]


def discharged_mass(out_dir, pairs):
    """m(t): CSV ``pea_silo_mass.csv`` (run, c_over_cmax, seed, t [s], m [kg]), then PNG."""
    cols = dict(run=[], c_over_cmax=[], seed=[], t=[], m=[])
    for i, (c, a) in enumerate(pairs):
        n = len(a["t"])
        cols["run"] += [i] * n; cols["c_over_cmax"] += [c["c_over_cmax"]] * n
        cols["seed"] += [c["seed"]] * n; cols["t"] += list(a["t"]); cols["m"] += list(a["m"])
    csv = os.path.join(out_dir, "pea_silo_mass.csv")
    io.write_csv(csv, cols, header_units=dict(t="s", m="kg"))
    d = io.read_csv(csv)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    colors = {0.0: "k", 0.1: "tab:blue", 0.25: "tab:orange", 1.0: "tab:red"}
    seen = set()
    for run in np.unique(d["run"]):
        r = d["run"] == run
        c = float(d["c_over_cmax"][r][0])
        ax.plot(d["t"][r], d["m"][r], color=colors.get(c, "tab:gray"), lw=1,
                label=None if c in seen else f"c = {c:g} c_max")
        seen.add(c)
    ax.grid(alpha=0.3)
    return [csv, finish_figure(fig, ax, os.path.join(out_dir, "pea_silo_mass.png"), xlabel="t since opening [s]",
                               ylabel="discharged mass m [kg]", legend=dict(fontsize=8), layout=True)]


def alpha_lambda_table(out_dir, cases):
    """α, λ, T against c/c_max: CSV ``pea_silo_alpha_lambda.csv`` (mean and std over
    the runs of each case; NaN where no fit/time), then a PNG with the paper's end
    points (α → 1, λ → 0 for mass flow; the blockade point, ``PAPER``)."""
    cs = sorted({c["c_over_cmax"] for c in cases})
    cols = dict(c_over_cmax=[], n_runs=[], n_blocked=[], alpha=[], alpha_std=[], lam=[], lam_std=[],
                T=[], T_std=[])

    def ms(vals):
        v = np.array([x for x in vals if x is not None], float)
        return (float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0) if v.size else (np.nan, np.nan)

    for c_rel in cs:
        sel = [c for c in cases if c["c_over_cmax"] == c_rel]
        a, sa = ms([c["alpha"] for c in sel])
        la, sl = ms([c["lam"] for c in sel])
        T, sT = ms([c["emptying_time_s"] for c in sel])
        for k, v in zip(cols, (c_rel, len(sel), sum(c["blocked"] for c in sel), a, sa, la, sl, T, sT)):
            cols[k].append(v)
    csv = os.path.join(out_dir, "pea_silo_alpha_lambda.csv")
    io.write_csv(csv, cols, header_units=dict(T="s", T_std="s"))
    d = io.read_csv(csv)
    plt = pyplot()
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(12.5, 3.6))
    ax1.errorbar(d["c_over_cmax"], d["alpha"], yerr=d["alpha_std"], fmt="o-", label="ours")
    # paper end points: α → 1, λ → 0 for mass flow (a limit, drawn at 1 and 0) and the blockade point
    ax1.plot([0, ps.C_MAX], [1.0, ps.PAPER["alpha_blockade"].value], "k*", ms=10, label="paper end points")
    ax1.set_ylabel("α")
    ax2.errorbar(d["c_over_cmax"], d["lam"], yerr=d["lam_std"], fmt="o-")
    ax2.plot([0, ps.C_MAX], [0.0, ps.PAPER["lambda_blockade"].value], "k*", ms=10)
    ax2.set_ylabel("λ (nondimensional)")
    ax3.errorbar(d["c_over_cmax"], d["T"], yerr=d["T_std"], fmt="o-", label="ours (emptied runs)")
    c_paper = [0.0] + [c for c, _ in ps.PAPER_WET_CASES]
    T_paper = [ps.PAPER["T_d"].value] + [ps.PAPER[k].value for _, k in ps.PAPER_WET_CASES]
    ax3.plot(c_paper, T_paper, "k*", ms=10, label="paper")
    ax3.set_yscale("log")
    ax3.set_ylabel("emptying time T [s]")
    for ax in (ax1, ax2, ax3):
        ax.set_xlim(-0.05, 1.08)
        ax.set_xlabel("c / c_max")
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    # one count per case in a box beside the panel: close cohesions (0.06, 0.075, 0.1) would
    # overprint labels placed at their x
    counts = "\n".join(f"{x:g}: {int(nb)}/{int(n)}" for x, n, nb in
                        zip(d["c_over_cmax"], d["n_runs"], d["n_blocked"]))
    ax3.text(1.03, 1.0, "blocked / runs\nc/c_max: n\n" + counts, transform=ax3.transAxes,
             fontsize=7, ha="left", va="top", family="monospace",
             bbox=dict(boxstyle="round", fc="white", ec="0.6"))
    ax3.legend(fontsize=8, loc="center right")
    ax3.set_title("emptying time (runs that emptied)", fontsize=9)
    fig.tight_layout()
    return [csv, save_png(fig, os.path.join(out_dir, "pea_silo_alpha_lambda.png"))]


def readings_heights(out_dir, runs, cases):
    """Dry h(t) under every reading: CSV ``pea_silo_readings.csv`` (long format: reading
    index, its label, run, kind 0 = free surface / 1 = h ∝ M, t [s], h / h(0)), then a
    PNG with one panel per kind.  [] when no dry run has a free-surface record."""
    by_id = {r.state_id: r for r in runs}
    dry = [c for c in cases if ps.is_dry(c) and "readings_by_time" in c
           and set(dict(c.get("variant") or [])) <= set(ps.READING_FIELDS)]
    keys = sorted({ps.reading_key(c) for c in dry}, key=lambda k: (k[0], k[1], k[2] or 0.0))
    cols = dict(reading=[], run=[], kind=[], t=[], h_rel=[])
    labels = {}
    for i, c in enumerate(sorted(dry, key=lambda c: (ps.reading_key(c)[0], c["seed"]))):
        run = by_id[c["state_id"]]
        rec = ps.height_record(run)
        fs = ps.free_surface_of(run, rec["t_open"])
        if fs is None:
            continue
        k = keys.index(ps.reading_key(c))
        labels[k] = ps.reading_label(ps.reading_key(c))
        t_m, m = ps.discharge_curve(rec["exit_t"], rec["exit_m"], rec["t_open"], rec["t_record_end"])
        for kind, (t, h) in enumerate((fs, (t_m, 1.0 - m / rec["bed_mass"]))):
            h = np.asarray(h, float) / float(h[0])
            n = len(t)
            cols["reading"] += [k] * n; cols["run"] += [i] * n; cols["kind"] += [kind] * n
            cols["t"] += list(t); cols["h_rel"] += list(h)
    if not cols["t"]:
        return []
    csv = os.path.join(out_dir, "pea_silo_readings.csv")
    io.write_csv(csv, cols, header_units=dict(t="s"))
    d = io.read_csv(csv)
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for kind, ax, title in ((0, axes[0], "free surface (camera)"), (1, axes[1], "h ∝ M (mass in the silo)")):
        seen = set()
        for run in np.unique(d["run"]):
            sel = (d["run"] == run) & (d["kind"] == kind)
            if not sel.any():
                continue
            k = int(d["reading"][sel][0])
            ax.plot(d["t"][sel], d["h_rel"][sel], color=colors[k % len(colors)], lw=1,
                    label=None if k in seen else labels[k])
            seen.add(k)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("t since opening [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("h / h(0)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return [csv, save_png(fig, os.path.join(out_dir, "pea_silo_readings.png"))]


def draw(fig_dir, runs, cases, summary):
    """All pea_silo figures (the pipeline's hook); returns the written paths (CSV and PNG)."""
    own = [c for c in cases if not c.get("variant")]
    pairs = _curves(runs, own)
    order = [c for c, _ in pairs]
    files = []
    files += height_panels(fig_dir, pairs)
    files += discharged_mass(fig_dir, pairs)
    files += alpha_lambda_table(fig_dir, order)
    files += readings_heights(fig_dir, runs, cases)
    return files


def early_warning_study(out_dir, data):
    """The early-warning study (``data``: its summary, :func:`analysis.pea_silo.build_early_warning`):
    CSV ``pea_silo_early_warning_runs.csv`` (every wet run: c/c_max, seed, blocked, emptied,
    emptying time [s], record length [s]) and ``pea_silo_early_warning_scores.csv`` (every
    scored record: c/c_max, seed, test 1 = held out, blocked, the rule's score and
    prediction, the rate-drop score [1] and prediction; +inf = nothing out in the window,
    NaN = the fit failed), then the PNG from the two CSVs.  Nothing is drawn for the
    scores when the test was not run (too few records)."""
    runs = [r for r in data.get("runs", []) if r["c_over_cmax"] > 0]
    cols = dict(c_over_cmax=[], seed=[], blocked=[], emptied=[], emptying_time_s=[], record_length_s=[])
    for r in runs:
        for k, v in zip(cols, (r["c_over_cmax"], r["seed"], int(r["outcome"] == "blocked"),
                               int(r["emptying_time_s"] is not None),
                               np.nan if r["emptying_time_s"] is None else r["emptying_time_s"], r["record_length_s"])):
            cols[k].append(v)
    csv_runs = os.path.join(out_dir, "pea_silo_early_warning_runs.csv")
    io.write_csv(csv_runs, cols, header_units=dict(emptying_time_s="s", record_length_s="s"))
    ew = data["early_warning"]
    recs = ew.get("records") or []
    sc = dict(c_over_cmax=[], seed=[], test=[], blocked=[], rule_score=[], rule_predicts_blocked=[],
              rate_drop_score=[], rate_drop_predicts_blocked=[])
    for r in recs:
        for k, v in zip(sc, (r["c_over_cmax"], r["seed"], int(r["split"] == "test"), int(r["blocked"]),
                             np.nan if r["rule_score"] is None else r["rule_score"], int(r["rule_predicts_blocked"]),
                             np.nan if r["rate_drop_score"] is None else r["rate_drop_score"],
                             int(r["rate_drop_predicts_blocked"]))):
            sc[k].append(v)
    csv_scores = os.path.join(out_dir, "pea_silo_early_warning_scores.csv")
    io.write_csv(csv_scores, sc)
    d, e = io.read_csv(csv_runs), io.read_csv(csv_scores)
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 3.9))
    ax = axes[0]
    jit = 0.0008 * (d["seed"] - 3.5) if len(d["seed"]) else d["seed"]
    em = d["emptied"] > 0
    ax.plot(d["c_over_cmax"][em] + jit[em], d["emptying_time_s"][em], "o", color="tab:blue", label="emptied: T")
    bl = d["blocked"] > 0
    ax.plot(d["c_over_cmax"][bl] + jit[bl], d["record_length_s"][bl], "x", color="tab:red",
            label="blocked: end of record")
    other = ~em & ~bl
    if other.any():
        ax.plot(d["c_over_cmax"][other] + jit[other], d["record_length_s"][other], "s", mfc="none", color="gray",
                label="still flowing at the cap")
    for c_rel, key in ps.PAPER_WET_CASES:
        ax.axhline(ps.PAPER[key].value, color="k", ls=":", lw=0.8)
        ax.text(ax.get_xlim()[0], ps.PAPER[key].value, f" paper T at {c_rel:g} c_max", fontsize=7, va="bottom")
    ax.set_xlabel("c / c_max")
    ax.set_ylabel("emptying time / record length [s]")
    ax.set_title("outcome of every wet run", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    rule = ew.get("rule")
    for ax, key, pred, title, th in (
            (axes[1], "rule_score", "rule_predicts_blocked",
             f"fitted rule: {rule['score']} of h ({rule['height']}), window {rule['window_fraction']:g} T_d"
             if rule else "fitted rule (not tested)", rule["threshold"] if rule else None),
            (axes[2], "rate_drop_score", "rate_drop_predicts_blocked",
             f"baseline: flow-rate drop, window {ew['flow_rate_drop_rule']['window_fraction']:g} T_d"
             if rule else "flow-rate drop (not tested)", ew["flow_rate_drop_rule"]["threshold"] if rule else None)):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("c / c_max")
        ax.set_ylabel("score (larger = nearer blockade)")
        ax.grid(alpha=0.3)
        if not len(e["seed"]):
            ax.text(0.5, 0.5, ew.get("status", "not tested"), transform=ax.transAxes, ha="center", va="center",
                    fontsize=7, wrap=True)
            continue
        y = e[key].copy()
        finite = np.isfinite(y)
        top = (np.nanmax(y[finite]) if finite.any() else 1.0) * 1.15 + 0.05
        bottom = (np.nanmin(y[finite]) if finite.any() else 0.0) - 0.05
        y[np.isposinf(y)] = top
        y[np.isnan(y)] = bottom
        x = e["c_over_cmax"] + 0.0008 * (e["seed"] - 3.5)
        for test, marker, lab in ((0, "o", "training"), (1, "^", "held out")):
            for blk, color, lab2 in ((1, "tab:red", "blocked"), (0, "tab:blue", "emptied")):
                m = (e["test"] == test) & (e["blocked"] == blk)
                ax.plot(x[m], y[m], marker, color=color, mfc=color if test else "none", label=f"{lab}, {lab2}")
        if th is not None and np.isfinite(th):
            ax.axhline(th, color="k", ls="--", lw=0.8, label="threshold")
        ax.legend(fontsize=6)
    fig.tight_layout()
    return [csv_runs, csv_scores, save_png(fig, os.path.join(out_dir, "pea_silo_early_warning.png"))]


def draw_study(name, fig_dir, runs, data):
    """The figures of a pea_silo study (the pipeline's hook): the early-warning study's
    (:func:`early_warning_study`); the other studies have their rows in the report and
    no figure of their own.  ``data`` None (the report's redraw of a stored study): nothing."""
    if name == "early_warning" and data is not None:
        return early_warning_study(fig_dir, data)
    return []
