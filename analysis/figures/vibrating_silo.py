"""Figures of seed 003 (vibrating silo).  Each figure writes its data as CSV first
(:func:`analysis.io.write_csv`) and draws the PNG from that CSV only.  The curves are
recomputed from the run records with the pure functions of :mod:`analysis.vibrating_silo`.

fig2_janssen      M_app against poured mass M, static and vibrating fill, with fits.
fig3_discharge    discharged mass against time since opening, every run.
fig5_bottom_walls mass carried by the bottom and by the walls, and discharged mass.
fig9_rate_vs_pressure  flow rate against bottom pressure during discharge.
fig4_beverloo     flow rate against orifice diameter with the Beverloo fits.
Box-size study (:func:`draw_study`): fig9_box_size, fig10_scaled_rate.
"""
from __future__ import annotations

import os

import numpy as np

from analysis import io
from analysis import vibrating_silo as V
from analysis.figures.common import finish_figure, pyplot, save_png

plt = pyplot()


def _paths(fig_dir, name):
    os.makedirs(fig_dir, exist_ok=True)
    return os.path.join(fig_dir, name + ".csv"), os.path.join(fig_dir, name + ".png")


def _label(f, a, D, mu_w):
    s = "static" if f == 0 else f"{f:g} Hz / {1e3 * a:g} mm"
    if mu_w == 0:
        s += ", frictionless walls"
    return s + f", D={1e3 * D:g} mm"


def _case_columns(c, n):
    return dict(frequency_Hz=np.full(n, c["frequency_Hz"]), amplitude_m=np.full(n, c["amplitude_m"]),
                orifice_diameter_m=np.full(n, c["orifice_diameter_m"]),
                friction_wall=np.full(n, c["friction_wall"]))


def _concat(parts):
    keys = parts[0].keys()
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def _stored(csv, parts, units):
    """The figure's data ``parts`` (dicts of equal-length columns) joined, written to
    ``csv`` and read back from it: the figure is drawn from the file only.  None when
    there are no parts."""
    if not parts:
        return None
    io.write_csv(csv, _concat(parts), units)
    return io.read_csv(csv)


def _run_table(csv, pairs, columns, units):
    """One block of rows per run of ``pairs`` = [(case, series)]: the case's columns
    (:func:`_case_columns`), then ``columns(series)`` (a dict of equal-length arrays;
    None leaves the run out); stored and read back by :func:`_stored`."""
    parts = []
    for c, s in pairs:
        cols = columns(s)
        if cols is not None:
            parts.append(dict(_case_columns(c, len(next(iter(cols.values())))), **cols))
    return _stored(csv, parts, units)


def _groups(d):
    key = np.c_[d["frequency_Hz"], d["amplitude_m"], d["orifice_diameter_m"], d["friction_wall"]]
    uniq = np.unique(key, axis=0)
    for u in uniq:
        sel = np.all(key == u, axis=1)
        yield _label(*u), sel


def _case_curves_png(d, png, x, y, fmt, line, **labels):
    """One curve per case of the stored table ``d``: column ``x`` against column ``y``
    × 1e3 (kg -> g, kg/s -> g/s), drawn with the format ``fmt`` and the line keywords
    ``line``; labelled and saved by :func:`finish_figure` (``labels``: its xlabel,
    ylabel, title, legend).  Returns the PNG path."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for lab, sel in _groups(d):
        ax.plot(d[x][sel], d[y][sel] * 1e3, fmt, label=lab, **line)
    return finish_figure(fig, ax, png, title_size=9, tight=True, **labels)


# ---- Fig. 2 ---------------------------------------------------------------------------
def fig2_janssen(fig_dir, static, vibrating):
    """M_app against M of the still and the vibrating fill (:class:`V.JanssenSet`), with fits."""
    csv, png = _paths(fig_dir, "fig2_janssen")
    parts = []
    for flag, js in ((0.0, static), (1.0, vibrating)):
        M, Ma, fit = js.poured_mass_kg, js.apparent_mass_kg, js.fit
        if len(M) == 0:
            continue
        Ms = fit.saturation_mass_kg if fit is not None else np.inf
        fitted = V.janssen_apparent_mass(M, Ms) if np.isfinite(Ms) else np.asarray(M, float)
        parts.append(dict(vibrating=np.full(len(M), flag), poured_mass=np.asarray(M, float),
                          apparent_mass=np.asarray(Ma, float), janssen_fit=fitted,
                          saturation_mass=np.full(len(M), Ms if np.isfinite(Ms) else -1.0)))
    d = _stored(csv, parts, dict(poured_mass="kg", apparent_mass="kg", janssen_fit="kg", saturation_mass="kg"))
    if d is None:
        return []
    fig, ax = plt.subplots(figsize=(5, 4))
    mmax = d["poured_mass"].max() * 1e3
    ax.plot([0, mmax], [0, mmax], "k--", lw=1, label="hydrostatic M_app = M")
    for flag, mk, name in ((0.0, "^", "static walls"), (1.0, "o", "vibrating walls (fill)")):
        sel = d["vibrating"] == flag
        if not sel.any():
            continue
        ax.plot(d["poured_mass"][sel] * 1e3, d["apparent_mass"][sel] * 1e3, mk, label=name)
        Ms = d["saturation_mass"][sel][0]
        if Ms > 0:
            m = np.linspace(0, mmax / 1e3, 100)
            ax.plot(m * 1e3, Ms * -np.expm1(-m / Ms) * 1e3, "-", lw=1,
                    label=f"Janssen fit M_s = {Ms * 1e3:.2f} g")
    return [csv, finish_figure(fig, ax, png, xlabel="poured mass M [g]",
                               ylabel="apparent mass on the bottom M_app [g]",
                               title="Janssen effect (seed 003 Fig. 2)", title_size=9,
                               legend=dict(fontsize=7), tight=True)]


# ---- Fig. 3 -------------------------------------------------------------------------------
def fig3_discharge(fig_dir, pairs):
    """Discharged mass against time since opening; ``pairs`` = [(case, series)]."""
    csv, png = _paths(fig_dir, "fig3_discharge")

    def discharge(s):   # runs with at least two exits
        t = s["discharge_t_s"]
        return dict(time=t, discharged_mass=s["discharge_m_kg"]) if len(t) >= 2 else None

    d = _run_table(csv, pairs, discharge, dict(time="s", discharged_mass="kg"))
    if d is None:
        return []
    return [csv, _case_curves_png(d, png, "time", "discharged_mass", "-", dict(lw=1.2),
                                  xlabel="time since opening [s]", ylabel="discharged mass [g]",
                                  title="discharge curves (seed 003 Fig. 3)", legend=dict(fontsize=6))]


# ---- Figs. 5-7 ----------------------------------------------------------------------------
def fig5_bottom_walls(fig_dir, pairs):
    """Mass on the bottom, on the walls and discharged against time; one panel per run."""
    csv, png = _paths(fig_dir, "fig5_bottom_walls")

    def masses(s):
        return dict(time=s["t_s"], bottom_mass=s["bottom_mass_kg"], wall_mass=s["wall_mass_kg"],
                    discharged_mass=s["discharged_kg"])

    d = _run_table(csv, pairs, masses, dict(time="s", bottom_mass="kg", wall_mass="kg", discharged_mass="kg"))
    if d is None:
        return []
    groups = list(_groups(d))
    ncol = min(3, len(groups))
    nrow = int(np.ceil(len(groups) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4 * ncol, 3 * nrow), squeeze=False)
    for ax, (lab, sel) in zip(axes.ravel(), groups):
        t = d["time"][sel]
        ax.plot(t, d["bottom_mass"][sel] * 1e3, color="0.7", label="bottom")
        ax.plot(t, d["wall_mass"][sel] * 1e3, color="0.35", label="walls")
        ax.plot(t, d["discharged_mass"][sel] * 1e3, "k", label="discharged")
        ax.axvline(0, color="k", lw=0.5, ls=":")
        ax.set_title(lab, fontsize=8)
        ax.set_xlabel("time - t_open [s]", fontsize=8)
        ax.set_ylabel("mass [g]", fontsize=8)
        ax.legend(fontsize=6)
    for ax in axes.ravel()[len(groups):]:
        ax.axis("off")
    fig.suptitle("mass carried by the bottom and the walls (seed 003 Figs. 5-7)", fontsize=9)
    fig.tight_layout()
    save_png(fig, png, tight=True)
    return [csv, png]


# ---- Fig. 9 --------------------------------------------------------------------------------
def fig9_rate_vs_pressure(fig_dir, pairs):
    """Flow rate against bottom pressure during the discharge, every run."""
    csv, png = _paths(fig_dir, "fig9_rate_vs_pressure")

    def rate_and_pressure(s):   # runs with a discharge window
        p = s["fig9_pressure_Pa"]
        return dict(bottom_pressure=p, flow_rate=s["fig9_flow_rate_kg_per_s"]) if len(p) else None

    d = _run_table(csv, pairs, rate_and_pressure, dict(bottom_pressure="Pa", flow_rate="kg/s"))
    if d is None:
        return []
    return [csv, _case_curves_png(d, png, "bottom_pressure", "flow_rate", ".", dict(ms=2),
                                  xlabel="bottom pressure [Pa]", ylabel="flow rate [g/s]",
                                  title="flow rate against bottom pressure (seed 003 Fig. 9)",
                                  legend=dict(fontsize=6, markerscale=4))]


# ---- Fig. 4 --------------------------------------------------------------------------------
def fig4_beverloo(fig_dir, cases, fits):
    """Flow rate against orifice diameter, with the Beverloo fits ``fits``
    ({(f, A): :class:`V.BeverlooCondition`})."""
    csv, png = _paths(fig_dir, "fig4_beverloo")
    ok = [c for c in cases if c["flow_rate_kg_per_s"] is not None]
    if not ok:
        return []
    cols = dict(frequency_Hz=np.array([c["frequency_Hz"] for c in ok]),
                amplitude_m=np.array([c["amplitude_m"] for c in ok]),
                orifice_diameter_m=np.array([c["orifice_diameter_m"] for c in ok]),
                friction_wall=np.array([c["friction_wall"] for c in ok]),
                flow_rate=np.array([c["flow_rate_kg_per_s"] for c in ok]),
                flow_rate_se=np.array([V._num(c["flow_rate_se_kg_per_s"]) for c in ok]))
    io.write_csv(csv, cols, dict(orifice_diameter_m="m", flow_rate="kg/s", flow_rate_se="kg/s"))
    d = io.read_csv(csv)
    fig, ax = plt.subplots(figsize=(5, 4))
    key = np.c_[d["frequency_Hz"], d["amplitude_m"], d["friction_wall"]]
    for u in np.unique(key, axis=0):
        sel = np.all(key == u, axis=1)
        lab = ("static" if u[0] == 0 else f"{u[0]:g} Hz / {1e3 * u[1]:g} mm") + (", frictionless walls" if u[2] == 0 else "")
        ax.errorbar(d["orifice_diameter_m"][sel] * 1e3, d["flow_rate"][sel] * 1e3, d["flow_rate_se"][sel] * 1e3,
                    fmt="o", label=lab)
        fk = (float(u[0]), float(u[1]))
        if fk in fits and u[2] > 0:
            b = fits[fk]
            f = b.fit
            Dg = np.linspace(d["orifice_diameter_m"][sel].min() * 0.9, d["orifice_diameter_m"][sel].max() * 1.1, 50)
            ax.plot(Dg * 1e3, V.beverloo_rate(Dg, f.C, f.k, b.bulk_density_kg_m3, b.grain_diameter_m) * 1e3, "-",
                    lw=1, label=f"Beverloo C={f.C:.2f}±{f.C_se:.2f}, k={f.k:.2f}±{f.k_se:.2f}")
    return [csv, finish_figure(fig, ax, png, xlabel="orifice diameter D [mm]", ylabel="flow rate W [g/s]",
                               title="Beverloo (seed 003 Fig. 4)", title_size=9,
                               legend=dict(fontsize=6), tight=True)]


def fig4_beverloo_region(fig_dir, fits):
    """The joint 95 % confidence region of (C, k) of every Beverloo fit with at least 3
    orifices (relative-residual contour, :func:`V.beverloo_confidence_region`), with the
    free fit and the fit at k fixed; the grids are stored in long format."""
    csv, png = _paths(fig_dir, "fig4_beverloo_region")
    parts, levels = [], {}
    for n, (key, b) in enumerate(sorted(fits.items())):
        D = [c["orifice_diameter_m"] for c in b.cases]
        W = [c["flow_rate_kg_per_s"] for c in b.cases]
        Cg, kg, ratio, level = V.beverloo_confidence_region(D, W, b.bulk_density_kg_m3, b.grain_diameter_m, b.fit)
        CC, KK = np.meshgrid(Cg, kg)
        parts.append(dict(condition=np.full(CC.size, n), C=CC.ravel(), k=KK.ravel(), ratio=ratio.ravel(),
                          level=np.full(CC.size, level)))
        levels[n] = (key, b)
    if not parts:
        return []
    io.write_csv(csv, _concat(parts), dict(C="1", k="1", ratio="1"))
    d = io.read_csv(csv)
    fig, ax = plt.subplots(figsize=(5, 4))
    for n, (key, b) in levels.items():
        sel = d["condition"] == n
        Cs, ks = np.unique(d["C"][sel]), np.unique(d["k"][sel])
        R = d["ratio"][sel].reshape(len(ks), len(Cs))
        lab = "static" if key[0] == 0 else f"{key[0]:g} Hz / {1e3 * key[1]:g} mm"
        cs = ax.contour(Cs, ks, R, levels=[d["level"][sel][0]], colors=[f"C{n}"])
        cs.collections[0].set_label(f"{lab}: 95 % region ({b.fit.n_points} orifices)")
        ax.plot(b.fit.C, b.fit.k, "o", color=f"C{n}")
        if b.fixed_k is not None:
            ax.errorbar(b.fixed_k.C, b.fixed_k.k, xerr=b.fixed_k.C_se, fmt="s", color=f"C{n}", mfc="none",
                        label=f"{lab}: k fixed at {b.fixed_k.k:g}")
    ax.axvspan(V.PAPER["beverloo_C"].lo, V.PAPER["beverloo_C"].hi, color="0.9", zorder=0, label="literature C")
    ax.set_xlabel("Beverloo C [1]")
    ax.set_ylabel("Beverloo k [1]")
    ax.legend(fontsize=6)
    ax.set_title("Beverloo fit: joint (C, k) confidence region", fontsize=9)
    save_png(fig, png, tight=True)
    return [csv, png]


def _pairs(runs, cases):
    """[(case, run_series(run))] for the runs that have a case (matched by state_id)."""
    by_id = {c["state_id"]: c for c in cases}
    return [(by_id[r.state_id], V.run_series(r)) for r in runs if r.state_id in by_id]


def draw(fig_dir, runs, cases, summary) -> list:
    """Every figure of the level's runs (run records ``runs``, their ``analyze_run``
    cases); returns the paths written (each CSV before its PNG)."""
    static, vib = V.janssen_sets(cases)
    pairs = _pairs(runs, cases)
    out = []
    out += fig2_janssen(fig_dir, static, vib)
    out += fig3_discharge(fig_dir, pairs)
    out += fig5_bottom_walls(fig_dir, pairs)
    out += fig9_rate_vs_pressure(fig_dir, pairs)
    fits = V.beverloo_fits(cases)
    out += fig4_beverloo(fig_dir, cases, fits)
    out += fig4_beverloo_region(fig_dir, fits)
    return out


# ---- box-size study: Figs. 9 and 10 -------------------------------------------------------
def draw_study(name, fig_dir, runs, data) -> list:
    """Figures of a study (``name``; only ``box_size``): flow rate against bottom pressure
    per box (Fig. 9) and the scaled rate (W(P) − W_static)/γ̇_wall (Fig. 10) of the
    vibrated runs, from the run records ``runs`` and the study summary ``data`` (its
    static rate per run); returns the paths written."""
    if name != "box_size":
        raise ValueError(f"draw_study: vibrating_silo has no study {name!r}")
    static_rate = {r["state_id"]: r["static_rate_kg_per_s"] for r in data["runs"]}
    out = []
    parts, scaled_parts = [], []
    for run in runs:
        c = V.analyze_run(run)
        s = V.run_series(run)
        n = len(s["fig9_pressure_Pa"])
        if n == 0:
            continue
        cols = dict(_case_columns(c, n), box_width=np.full(n, c["box_width_m"]),
                    bottom_pressure=s["fig9_pressure_Pa"], flow_rate=s["fig9_flow_rate_kg_per_s"])
        parts.append(cols)
        w_static = static_rate.get(c["state_id"])
        if c["frequency_Hz"] > 0 and w_static is not None:
            # the seed's wall-induced shear rate 4 v_wall / W (the measured amplitudes are in the JSON)
            scaled_parts.append(dict(cols, scaled_rate=V.scaled_flow_rate(s["fig9_flow_rate_kg_per_s"], w_static,
                                                                          c["wall_shear_rate_estimate_per_s"])))
    if not parts:
        return out
    for fig_name, rows, ykey, ylabel, title in (
            ("fig9_box_size", parts, "flow_rate", "flow rate [g/s]",
             "flow rate against bottom pressure, two boxes (seed 003 Fig. 9)"),
            ("fig10_scaled_rate", scaled_parts, "scaled_rate", "(W − W_static) / (4 v_wall / W) [g]",
             "scaled flow rate (seed 003 Fig. 10)")):
        if not rows:
            continue
        csv, png = _paths(fig_dir, fig_name)
        units = dict(box_width="m", bottom_pressure="Pa", flow_rate="kg/s")
        if ykey == "scaled_rate":
            units["scaled_rate"] = "kg"
        d = _stored(csv, rows, units)
        fig, ax = plt.subplots(figsize=(5.5, 4))
        key = np.c_[d["box_width"], d["frequency_Hz"], d["amplitude_m"]]
        for u in np.unique(key, axis=0):
            sel = np.all(key == u, axis=1)
            lab = f"W = {1e3 * u[0]:.0f} mm, " + ("static" if u[1] == 0 else f"{u[1]:g} Hz / {1e3 * u[2]:g} mm")
            ax.plot(d["bottom_pressure"][sel], d[ykey][sel] * 1e3, ".", ms=2, label=lab)
        out += [csv, finish_figure(fig, ax, png, xlabel="bottom pressure [Pa]", ylabel=ylabel,
                                   title=title, title_size=9, legend=dict(fontsize=6, markerscale=4),
                                   tight=True)]
    return out
