"""Figures of silo_bottoms_2d (seed 002): discharge curves, bottom-segment pressures
against time, the average bottom pressure (its Fig. 9), flow-pattern snapshots
coloured by layers (its Fig. 6), the outlet-flowing timeline of the double bottom
(its Fig. 8 arches), the arch grains, and the arching study's timeline.

:func:`draw` and :func:`draw_study` are called by :mod:`analysis.pipeline`; the curves
are recomputed from the run records with :func:`analysis.silo_bottoms_2d.run_arrays`.
Each figure writes its data as CSV first (:func:`analysis.io.write_csv`) and draws the
PNG from that CSV only (Agg backend; temporary name + ``os.replace``).
"""
from __future__ import annotations

import os

import numpy as np

from analysis import io
from analysis import silo_bottoms_2d as an
from analysis.figures.common import finish_figure, pyplot, save_png
from silolib.geometry.box import slot_bottom_profile

N_LAYERS = 6               # colour layers of the flow-pattern snapshot (bed height / N_LAYERS thick)
TIMELINE_DT_S = 0.01       # resolution of the flowing timeline [s]
STUDY_FLOWING_WINDOW_S = 0.2   # arching-study timeline: an outlet is drawn flowing this long after an exit [s]
BOTTOM_CODE = {b: k for k, b in enumerate(an.BOTTOM_ORDER)}


def _items(runs, cases) -> list:
    """(case, :func:`an.run_arrays` of its run) for each case, in the order of ``cases``."""
    by_id = {r.state_id: r for r in runs}
    return [(c, an.run_arrays(by_id[c["state_id"]])) for c in cases if c["state_id"] in by_id]


def discharge_csv(items, path):
    """Long format: bottom code (0 flat, 1 hopper, 2 double), outlet, t [s], mass [kg]."""
    cols = dict(bottom=[], outlet=[], t=[], mass=[])
    for c, a in items:
        s = a["series"]
        n_out = int(s["outlet"].max()) + 1 if len(s["outlet"]) else 1
        for j in [-1] + list(range(n_out)):   # -1: all outlets together
            sel = np.ones(len(s["ex_t"]), bool) if j < 0 else s["outlet"] == j
            tt, mm = (np.r_[0.0, np.sort(s["ex_t"][sel])], np.r_[0.0, np.cumsum(s["ex_m"][sel][np.argsort(s["ex_t"][sel])])])
            tt, mm = np.r_[tt, s["t_end"]], np.r_[mm, mm[-1]]
            cols["bottom"] += [BOTTOM_CODE[c["bottom"]]] * len(tt)
            cols["outlet"] += [j] * len(tt)
            cols["t"] += list(tt)
            cols["mass"] += list(mm)
    return io.write_csv(path, cols, dict(t="s", mass="kg"))


def discharge_png(csv_path, png_path):
    d = io.read_csv(csv_path)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for b, k in BOTTOM_CODE.items():
        for j, ls in ((-1, "-"), (0, ":"), (1, "--")):
            sel = (d["bottom"] == k) & (d["outlet"] == j)
            if not sel.any() or (j >= 0 and b != "double"):
                continue
            ax.step(d["t"][sel], d["mass"][sel], where="post", ls=ls, color=f"C{k}",
                    label=b if j < 0 else f"{b}, {'left' if j == 0 else 'right'} outlet")
    return finish_figure(fig, ax, png_path, xlabel="time since opening [s]", ylabel="discharged mass [kg]",
                         legend=dict(fontsize=8), layout=True)


def pressure_csv(items, path):
    """Long format: bottom code, t [s], p_0 … p_9 [Pa] (segments left to right), mean [Pa]."""
    n_seg = max(a["series"]["pressure"].shape[1] for _, a in items)
    cols = {"bottom": [], "t": []}
    for k in range(n_seg):
        cols[f"p_{k}"] = []
    cols["p_mean"] = []
    for c, a in items:
        s = a["series"]
        cols["bottom"] += [BOTTOM_CODE[c["bottom"]]] * len(s["t"])
        cols["t"] += list(s["t"])
        for k in range(n_seg):
            cols[f"p_{k}"] += list(s["pressure"][:, k])
        cols["p_mean"] += list(s["mean_bottom"])
    return io.write_csv(path, cols, {"t": "s", **{k: "Pa" for k in cols if k.startswith("p_")}})


def pressure_png(csv_path, png_path):
    d = io.read_csv(csv_path)
    seg = sorted(k for k in d if k.startswith("p_") and k != "p_mean")
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), sharey=True)
    for b, k in BOTTOM_CODE.items():
        ax = axes[k]
        sel = d["bottom"] == k
        if not sel.any():
            continue
        cmap = plt.get_cmap("viridis")
        for i, name in enumerate(seg):
            ax.plot(d["t"][sel], d[name][sel], color=cmap(i / max(len(seg) - 1, 1)), lw=0.8,
                    label=f"segment {i}" if k == 0 else None)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_title(b)
        ax.set_xlabel("time since opening [s]")
    axes[0].set_ylabel("normal pressure [Pa]")
    axes[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return save_png(fig, png_path)


def mean_pressure_png(csv_path, png_path):
    """Seed 002 Fig. 9 analogue: average normal pressure along the bottom against time."""
    d = io.read_csv(csv_path)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for b, k in BOTTOM_CODE.items():
        sel = d["bottom"] == k
        ax.plot(d["t"][sel], d["p_mean"][sel], color=f"C{k}", label=b)
    ax.axvline(0.0, color="k", lw=0.5)
    return finish_figure(fig, ax, png_path, xlabel="time since opening [s]",
                         ylabel="mean normal pressure on the bottom [Pa]", legend={}, layout=True)


def pattern_csv(items, path):
    """Grains of the flow-pattern snapshot (about half the bed left): bottom code, x, z [m], layer (0/1 from the height at
    the opening), vx, vz [m/s], displacement since the opening [m]."""
    cols = dict(bottom=[], x=[], z=[], layer=[], vx=[], vz=[], displacement=[])
    for c, a in items:
        f = a["pattern"]
        ids0 = f["initial_ids"]
        p0 = f["initial_positions_xz"]
        layer0 = an.layer_index(p0[:, 1], max(p0[:, 1].max(), 1e-3) / N_LAYERS)
        index = {int(i): k for k, i in enumerate(ids0)}
        ids1, p1, v1 = f["last_ids"], f["last_pos"], f["last_vel"]
        k0 = np.array([index[int(i)] for i in ids1], int)
        cols["bottom"] += [BOTTOM_CODE[c["bottom"]]] * len(ids1)
        cols["x"] += list(p1[:, 0])
        cols["z"] += list(p1[:, 1])
        cols["layer"] += list(layer0[k0])
        cols["vx"] += list(v1[:, 0])
        cols["vz"] += list(v1[:, 1])
        cols["displacement"] += list(np.linalg.norm(p1 - p0[k0], axis=1))
    return io.write_csv(path, cols, dict(x="m", z="m", vx="m/s", vz="m/s", displacement="m"))


def outline_csv(items, path):
    """Bottom outline of each case: bottom code, x, z [m] (NaN rows separate pieces)."""
    cols = dict(bottom=[], x=[], z=[])
    for c, a in items:
        p = a["geometry"]
        lines = _profile_lines(p)
        lines = [[(0.0, p["height"])] + lines[0]] + lines[1:-1] + [lines[-1] + [(p["width"], p["height"])]]
        for line in lines:
            for x, z in list(line) + [(np.nan, np.nan)]:
                cols["bottom"].append(BOTTOM_CODE[c["bottom"]])
                cols["x"].append(x)
                cols["z"].append(z)
    return io.write_csv(path, cols, dict(x="m", z="m"))


def _profile_lines(geometry) -> list:
    """The bottom's polylines of a run: its stored outline (NaN rows separate the
    pieces), else the hopper profile of its width, outlet and angle."""
    prof = geometry.get("profile")
    if prof is None:
        lines, _, _ = slot_bottom_profile(geometry["width"], geometry["outlet_width"], geometry["angle"],
                                          geometry["n_outlets"])
        return lines
    lines, cur = [], []
    for x, z in np.asarray(prof, float).reshape(-1, 2):
        if np.isfinite(x):
            cur.append((float(x), float(z)))
        elif cur:
            lines.append(cur)
            cur = []
    if cur:
        lines.append(cur)
    return lines


def pattern_png(csv_path, png_path, dead_threshold_m, outline_path=None, titles=None):
    d = io.read_csv(csv_path)
    o = io.read_csv(outline_path) if outline_path else None
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(11, 5), sharey=True)
    ztop = float(np.nanmax(d["z"])) + 0.02 if len(d["z"]) else 1.0
    if o is not None:
        ztop = max(ztop, float(np.nanmax(o["z"])))
    for b, k in BOTTOM_CODE.items():
        ax = axes[k]
        sel = d["bottom"] == k
        ax.set_title(f"{b}, t = {titles[b]:.2f} s" if titles and b in titles else b)
        ax.set_xlabel("x [m]")
        if o is not None:
            so = o["bottom"] == k
            ax.plot(o["x"][so], o["z"][so], "k-", lw=1)
            ax.set_xlim(-0.01, float(np.nanmax(o["x"])) + 0.01 if so.any() else 0.41)
        ax.set_ylim(-0.01, ztop)
        ax.set_aspect("equal")
        if not sel.any():
            continue
        colours = np.where(d["layer"][sel] > 0, "tab:orange", "tab:blue")
        ax.scatter(d["x"][sel], d["z"][sel], s=3, c=colours, linewidths=0)
        dead = sel & (d["displacement"] < dead_threshold_m)
        ax.scatter(d["x"][dead], d["z"][dead], s=2, c="k", linewidths=0, label="moved < threshold")
        ax.quiver(d["x"][sel][::5], d["z"][sel][::5], d["vx"][sel][::5], d["vz"][sel][::5],
                  angles="xy", scale=10, width=0.002, alpha=0.6)
    axes[0].set_ylabel("z [m]")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return save_png(fig, png_path)


def timeline_csv(item, path):
    """Double bottom: t [s] and flowing_0/1 (1 if a grain left that outlet within the
    arch window)."""
    case, a = item
    s = a["series"]
    t, flowing = an.flowing_timeline(s["ex_t"], s["outlet"], 2, 0.0, s["t_end"],
                                     case["arch_window_s"], TIMELINE_DT_S)
    return io.write_csv(path, dict(t=t, flowing_left=flowing[:, 0], flowing_right=flowing[:, 1]), dict(t="s"))


def timeline_png(csv_path, png_path):
    d = io.read_csv(csv_path)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 2.2))
    ax.fill_between(d["t"], 1.05, 1.05 + 0.8 * d["flowing_left"], step="post", color="C0", label="left outlet flowing")
    ax.fill_between(d["t"], 0.0, 0.8 * d["flowing_right"], step="post", color="C3", label="right outlet flowing")
    ax.set_yticks([0.4, 1.45])
    ax.set_yticklabels(["right", "left"])
    ax.set_xlabel("time since opening [s]")
    ax.set_title("double-opening bottom: outlets flowing")
    fig.tight_layout()
    return save_png(fig, png_path)


#: arch panels drawn at most
MAX_ARCH_PANELS = 4


def arches_csv(items, path):
    """Grains near a stopped outlet at its arch snapshot: one row per grain, with the
    panel (event) index, bottom, outlet, time since opening [s], x, z, r [m] and
    in_arch (1 for the arch found by analysis.silo_bottoms_2d.arch_grains)."""
    cols = {k: [] for k in ("panel", "outlet", "t", "x", "z", "r", "in_arch", "bottom_code", "outlet_width",
                            "wall_angle", "wall_angle_left", "wall_angle_right")}
    k = 0
    for cs, a in items:
        for v in a["arches"]:
            if k >= MAX_ARCH_PANELS:
                break
            flag = np.zeros(len(v["x"]))
            flag[v["arch"]] = 1.0
            n = len(v["x"])
            cols["panel"] += [k] * n
            cols["outlet"] += [v["outlet"]] * n
            cols["t"] += [v["t_s"]] * n
            cols["x"] += list(v["x"] - v["centre"])
            cols["z"] += list(v["z"])
            cols["r"] += list(v["r"])
            cols["in_arch"] += list(flag)
            cols["bottom_code"] += [an.BOTTOM_ORDER.index(cs["bottom"])] * n
            cols["outlet_width"] += [a["geometry"]["outlet_width"]] * n
            cols["wall_angle"] += [a["geometry"]["angle"]] * n
            both = [a["geometry"]["angle"]] * 2           # runs that stored one angle for both sides
            sides = (a["geometry"].get("wall_angles") or [both] * (v["outlet"] + 1))[v["outlet"]]
            cols["wall_angle_left"] += [sides[0]] * n
            cols["wall_angle_right"] += [sides[1]] * n
            k += 1
    if k == 0:
        return None
    return io.write_csv(path, {c: np.array(v, float) for c, v in cols.items()},
                        dict(t="s", x="m", z="m", r="m", outlet_width="m", wall_angle="deg", wall_angle_left="deg",
                             wall_angle_right="deg"))


def arches_png(csv_path, png_path):
    d = io.read_csv(csv_path)
    panels = sorted(set(int(v) for v in d["panel"]))
    plt = pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.0), squeeze=False)
    for ax, k in zip(axes[0], panels):
        sel = d["panel"] == k
        for x, z, r, a in zip(d["x"][sel], d["z"][sel], d["r"][sel], d["in_arch"][sel]):
            ax.add_patch(plt.Circle((1e3 * x, 1e3 * z), 1e3 * r, color="C3" if a else "0.7", lw=0))
        i0 = np.where(sel)[0][0]
        ax.set_title(f"{an.BOTTOM_ORDER[int(d['bottom_code'][i0])]}, outlet {int(d['outlet'][i0])}, "
                     f"t = {d['t'][i0]:.2f} s\n{int(d['in_arch'][sel].sum())} arch grains", fontsize=8)
        ax.set_aspect("equal")
        lim = 1e3 * max(np.abs(d["x"][sel]).max(), d["z"][sel].max()) + 5
        half = 0.5e3 * d["outlet_width"][i0]
        sides = {-1: d.get("wall_angle_left", d["wall_angle"])[i0], 1: d.get("wall_angle_right", d["wall_angle"])[i0]}
        for sign, deg in sides.items():   # the bottom walls from the outlet edges
            a = np.radians(deg)
            ax.plot([sign * half, sign * (half + 2 * lim * np.cos(a))], [0.0, 2 * lim * np.sin(a)], "k-", lw=1)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-10, lim)
        ax.set_xlabel("x − outlet centre [mm]")
    axes[0][0].set_ylabel("z [mm]")
    fig.tight_layout()
    return save_png(fig, png_path)


def arch_study_csv(items, path):
    """Per run (column block k): t [s since opening] and flowing_k_left/right (0/1: a grain
    left that outlet within the last STUDY_FLOWING_WINDOW_S)."""
    t_max = max(a["series"]["t_end"] for _, a in items)
    t = np.arange(0.0, t_max + TIMELINE_DT_S, TIMELINE_DT_S)
    cols = dict(t=t)
    for k, (c, a) in enumerate(items):
        s = a["series"]
        tt, fl = an.flowing_timeline(s["ex_t"], s["outlet"], 2, 0.0, s["t_end"], STUDY_FLOWING_WINDOW_S,
                                     TIMELINE_DT_S)
        for j, side in enumerate(("left", "right")):
            v = np.interp(t, tt, fl[:, j], right=np.nan)
            cols[f"flowing_{k}_{side}"] = np.where(t <= s["t_end"], np.round(v), np.nan)
    return io.write_csv(path, cols, dict(t="s"))


def arch_study_png(csv_path, png_path, labels):
    d = io.read_csv(csv_path)
    n = len(labels)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 0.45 * n + 1.2))
    for k, lab in enumerate(labels):
        y = n - 1 - k
        for j, (side, col) in enumerate((("left", "C0"), ("right", "C3"))):
            v = d[f"flowing_{k}_{side}"]
            ok = np.isfinite(v)
            ax.fill_between(d["t"][ok], y + 0.05 + 0.45 * j, y + 0.05 + 0.45 * j + 0.4 * v[ok], step="post",
                            color=col, lw=0, label=f"{side} outlet flowing" if k == 0 else None)
            ax.plot(d["t"][ok][-1:], [y + 0.5], "k|", ms=10)
    ax.set_yticks([n - 1 - k + 0.5 for k in range(n)])
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_xlabel("time since opening [s]")
    ax.set_title(f"double bottom: outlet flowing = a grain out in the last {STUDY_FLOWING_WINDOW_S:g} s; "
                 "| = end of run", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return save_png(fig, png_path)


BROKE_BY_CODE = {"standing": 0, "other_outlet_flow": 1, "unforced": 2}


def arch_timeline_csv(items, flowing_path, events_path):
    """Double-bottom runs, one block each: t [s since opening] and flowing_k_left/right
    (0/1: a grain left that outlet within the arch window); and one row per arch event:
    run k, outlet, start and end [s], broke_by code (:data:`BROKE_BY_CODE`)."""
    t_max = max(a["series"]["t_end"] for _, a in items)
    t = np.arange(0.0, t_max + TIMELINE_DT_S, TIMELINE_DT_S)
    cols = dict(t=t)
    ev = dict(run=[], outlet=[], t_start=[], t_end=[], broke_by=[])
    for k, (c, a) in enumerate(items):
        s = a["series"]
        tt, fl = an.flowing_timeline(s["ex_t"], s["outlet"], 2, 0.0, s["t_end"], a["window"], TIMELINE_DT_S)
        for j, side in enumerate(("left", "right")):
            v = np.interp(t, tt, fl[:, j], right=np.nan)
            cols[f"flowing_{k}_{side}"] = np.where(t <= s["t_end"], np.round(v), np.nan)
        for e in a["events"]:
            ev["run"].append(k)
            ev["outlet"].append(e["outlet"])
            ev["t_start"].append(e["t_start_s"])
            ev["t_end"].append(e["t_end_s"])
            ev["broke_by"].append(BROKE_BY_CODE[e["broke_by"]])
    io.write_csv(flowing_path, cols, dict(t="s"))
    io.write_csv(events_path, {k: np.array(v, float) for k, v in ev.items()}, dict(t_start="s", t_end="s"))
    return flowing_path, events_path


def arch_timeline_png(flowing_path, events_path, png_path, labels):
    """Which outlet flows (thin bars) and the arches (thick bars over the outlet: grey =
    still standing at the end, red = broke while the other outlet flowed, blue = broke
    with no flow elsewhere), one row per double-bottom run."""
    d = io.read_csv(flowing_path)
    e = io.read_csv(events_path) if os.path.getsize(events_path) and open(events_path).read().count("\n") > 1 else None
    n = len(labels)
    colours = {0: "0.4", 1: "C3", 2: "C0"}
    names = {0: "arch standing at the end", 1: "arch broke, other outlet flowing", 2: "arch broke, no flow elsewhere"}
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 0.9 * n + 2.0))
    seen = set()
    for k, lab in enumerate(labels):
        y = n - 1 - k
        for j, side in enumerate(("left", "right")):
            v = d[f"flowing_{k}_{side}"]
            ok = np.isfinite(v)
            ax.fill_between(d["t"][ok], y + 0.05 + 0.45 * j, y + 0.05 + 0.45 * j + 0.15 * v[ok], step="post",
                            color="C2", lw=0, label="outlet flowing" if (k == 0 and j == 0) else None)
            ax.plot(d["t"][ok][-1:], [y + 0.5], "k|", ms=12)
        if e is not None:
            sel = np.atleast_1d(e["run"]) == k
            for o, t0, t1, b in zip(np.atleast_1d(e["outlet"])[sel], np.atleast_1d(e["t_start"])[sel],
                                    np.atleast_1d(e["t_end"])[sel], np.atleast_1d(e["broke_by"])[sel]):
                b = int(b)
                ax.broken_barh([(t0, t1 - t0)], (y + 0.25 + 0.45 * int(o), 0.2), color=colours[b],
                               label=names[b] if b not in seen else None)
                seen.add(b)
    ax.set_yticks([n - 1 - k + 0.5 for k in range(n)])
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_xlabel("time since opening [s]")
    ax.set_title("double bottom, per run: left outlet (lower half of a row), right outlet (upper half);\n"
                 "thin = flowing, thick = arch; | = end of run", fontsize=8)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=2, frameon=False)
    fig.tight_layout()
    return save_png(fig, png_path)


def damping_csv(data, path):
    """Damping study: ζ, bottom code, time step [s], grains/s, kg/s, arched (0/1)."""
    rows = data["damping_study"]
    cols = dict(zeta=[r["zeta"] for r in rows], bottom=[BOTTOM_CODE[r["bottom"]] for r in rows],
                timestep=[r["timestep_s"] for r in rows], grains_per_s=[r["grains_per_s"] for r in rows],
                kg_per_s=[r["mean_flow_rate_kg_per_s"] for r in rows], arched=[float(r["arched"]) for r in rows])
    return io.write_csv(path, cols, dict(timestep="s", grains_per_s="1/s", kg_per_s="kg/s"))


def damping_png(csv_path, png_path, seed_bound):
    d = io.read_csv(csv_path)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for b, k in BOTTOM_CODE.items():
        sel = d["bottom"] == k
        if not sel.any():
            continue
        order = np.argsort(d["zeta"][sel])
        ax.plot(d["zeta"][sel][order], d["grains_per_s"][sel][order], "o-", color=f"C{k}", label=b)
        arched = sel & (d["arched"] > 0)
        ax.plot(d["zeta"][arched], d["grains_per_s"][arched], "kx", ms=9, label="arched" if k == 2 else None)
    ax.axhline(seed_bound, color="k", ls="--", lw=1, label=f"seed: <= {seed_bound:.0f} grains/s")
    ax.set_xscale("log")
    ax.set_yscale("log")
    return finish_figure(fig, ax, png_path, xlabel="normal damping ratio zeta of the lightest pair [1]",
                         ylabel="mean discharge rate [grains/s]", legend=dict(fontsize=8), layout=True)


def equal_mass_csv(data, path):
    """Equal-mass study, long format: quantity code (0 flow rate [kg/s], 1 mean bottom
    pressure [Pa], 2 bottom force / bed weight), bottom code, fraction, seed index, value."""
    cols = dict(quantity=[], bottom=[], fraction=[], seed=[], value=[])
    for q, key in enumerate(("flow_rate_at_mass_fraction", "bottom_pressure_at_mass_fraction",
                             "normalised_bottom_pressure")):
        for f, samples in data["values"][key].items():
            for b, vals in samples.items():
                for i, v in enumerate(vals):
                    if v is None:
                        continue
                    cols["quantity"].append(q)
                    cols["bottom"].append(BOTTOM_CODE[b])
                    cols["fraction"].append(float(f))
                    cols["seed"].append(i)
                    cols["value"].append(v)
    return io.write_csv(path, cols)


def equal_mass_png(csv_path, png_path):
    d = io.read_csv(csv_path)
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    labels = ("flow rate [kg/s]", "mean bottom pressure [Pa]", "bottom force / current bed weight [1]")
    for q, ax in enumerate(axes):
        for b, k in BOTTOM_CODE.items():
            sel = (d["quantity"] == q) & (d["bottom"] == k)
            if not sel.any():
                continue
            fr = np.unique(d["fraction"][sel])
            lo = [d["value"][sel & (d["fraction"] == f)].min() for f in fr]
            hi = [d["value"][sel & (d["fraction"] == f)].max() for f in fr]
            mid = [d["value"][sel & (d["fraction"] == f)].mean() for f in fr]
            off = 0.004 * (k - 1)
            ax.errorbar(100 * (fr + off), mid, yerr=[np.subtract(mid, lo), np.subtract(hi, mid)], fmt="o-",
                        color=f"C{k}", capsize=3, label=b)
        ax.set_xlabel("discharged mass [% of the bed]")
        ax.set_ylabel(labels[q])
    axes[0].legend(fontsize=8)
    fig.suptitle("equal discharged mass: mean and range over the seeds", fontsize=10)
    fig.tight_layout()
    return save_png(fig, png_path)


READING_CODE = {"flat": 0, "hopper": 1, "w_hoppers": 2, "flat_two_slots": 3, "lambda_roof": 4}


def readings_csv(data, path):
    """Double-readings study: reading code (:data:`READING_CODE`), segment, mean pressure over
    the seeds at equal mass [Pa], outlet segment (0/1)."""
    cols = dict(reading=[], segment=[], pressure=[], at_outlet=[])
    for r, g in data["readings"].items():
        for k, v in enumerate(g["segment_pressure_equal_mass_Pa"]):
            cols["reading"].append(READING_CODE[r])
            cols["segment"].append(k)
            cols["pressure"].append(np.nan if v is None else v)
            cols["at_outlet"].append(float(k in g["outlet_segments"]))
    return io.write_csv(path, cols, dict(pressure="Pa"))


def readings_png(csv_path, png_path):
    d = io.read_csv(csv_path)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    codes = sorted(set(int(c) for c in d["reading"]))
    width = 0.8 / max(len(codes), 1)
    names = {v: k for k, v in READING_CODE.items()}
    for i, c in enumerate(codes):
        sel = d["reading"] == c
        ax.bar(d["segment"][sel] + (i - 0.5 * (len(codes) - 1)) * width, d["pressure"][sel], width,
               color=f"C{i}", label=names[c],
               edgecolor=["k" if a else "none" for a in d["at_outlet"][sel]])
    return finish_figure(fig, ax, png_path, xlabel="bottom segment (equal wall lengths, from the left; black edge: "
                         "touches an outlet)", ylabel="mean normal pressure at equal mass [Pa]",
                         title="bottom pressure per segment while 5-45 % of the bed left (mean over the seeds)",
                         title_size=9, legend=dict(fontsize=8), layout=True)


def _run_items(runs) -> list:
    """(case, run arrays) of every run, the case from :func:`an.analyze_run`."""
    return [(an.analyze_run(r), an.run_arrays(r)) for r in runs]


def _timeline(items, fig_dir, stem) -> list:
    labels = [f"{c.get('double_bottom_reading') or 'w_hoppers'}, seed {c['seed']}, {c['n_grains']} discs: "
              f"{c['discharge_end']}" for c, _ in items]
    fl, ev = arch_timeline_csv(items, os.path.join(fig_dir, f"{stem}.csv"), os.path.join(fig_dir, f"{stem}_events.csv"))
    return [fl, ev, arch_timeline_png(fl, ev, os.path.join(fig_dir, f"{stem}.png"), labels)]


def draw_study(name, fig_dir, runs, data) -> list:
    """The arching study's figures (``name`` "arches"): which outlet is flowing, per run
    (``arch_study.{csv,png}``), and its first arches (``arch_study_arches.{csv,png}``);
    ``data`` is the study's summary (:func:`analysis.silo_bottoms_2d.build_arches`).
    Returns the paths written."""
    if name == "damping":
        c = damping_csv(data, os.path.join(fig_dir, "damping_study.csv"))
        return [c, damping_png(c, os.path.join(fig_dir, "damping_study.png"), data["seed_max_grains_per_s"])]
    if name == "equal_mass":
        c = equal_mass_csv(data, os.path.join(fig_dir, "equal_mass.csv"))
        return [c, equal_mass_png(c, os.path.join(fig_dir, "equal_mass.png"))]
    if name == "double_readings":
        c = readings_csv(data, os.path.join(fig_dir, "double_readings.csv"))
        out = [c, readings_png(c, os.path.join(fig_dir, "double_readings.png"))]
        items = [(c, a) for c, a in _run_items(runs) if c["bottom"] == "double"]
        if items:
            out += _timeline(items, fig_dir, "double_readings_arch_timeline")
        return out
    if name != "arches":
        raise ValueError(f"name: silo_bottoms_2d has no study {name!r} to draw (it has arches, damping, "
                         "equal_mass, double_readings)")
    rows = data["runs"]
    items = _items(runs, rows)
    if not items:
        return []
    labels = [f"D = {1e3 * r['outlet_width_m']:.0f} mm, seed {r['seed']}: {r['discharge_end']}"
              for r, _ in items]
    out = []
    c = arch_study_csv(items, os.path.join(fig_dir, "arch_study.csv"))
    out += [c, arch_study_png(c, os.path.join(fig_dir, "arch_study.png"), labels)]
    c = arches_csv([({"bottom": "double", **r}, a) for r, a in items], os.path.join(fig_dir, "arch_study_arches.csv"))
    if c is not None:
        out += [c, arches_png(c, os.path.join(fig_dir, "arch_study_arches.png"))]
    return out


def draw(fig_dir, runs, cases, summary) -> list:
    """Every figure of the base case of each bottom (``summary.numbers["cases"]``);
    returns the paths written (CSV before the PNG drawn from it)."""
    items = _items(runs, summary.numbers["cases"])
    if not items:
        return []
    out = []
    c = discharge_csv(items, os.path.join(fig_dir, "discharge.csv"))
    out += [c, discharge_png(c, os.path.join(fig_dir, "discharge.png"))]
    c = pressure_csv(items, os.path.join(fig_dir, "segment_pressure.csv"))
    out += [c, pressure_png(c, os.path.join(fig_dir, "segment_pressure.png")),
            mean_pressure_png(c, os.path.join(fig_dir, "mean_bottom_pressure.png"))]
    c = pattern_csv(items, os.path.join(fig_dir, "flow_pattern.csv"))
    co = outline_csv(items, os.path.join(fig_dir, "flow_pattern_outline.csv"))
    out += [c, co, pattern_png(c, os.path.join(fig_dir, "flow_pattern.png"), items[0][0]["dead_zone_threshold_m"], co,
                               {cs["bottom"]: cs["pattern_snapshot_time_s"] for cs, _ in items})]
    dbl = [it for it in items if it[0]["bottom"] == "double"]
    if dbl:
        c = timeline_csv(dbl[0], os.path.join(fig_dir, "double_outlet_timeline.csv"))
        out += [c, timeline_png(c, os.path.join(fig_dir, "double_outlet_timeline.png"))]
    c = arches_csv(items, os.path.join(fig_dir, "arches.csv"))
    if c is not None:
        out += [c, arches_png(c, os.path.join(fig_dir, "arches.png"))]
    # every double-bottom run of the folder (all seeds and readings): outlets and arches
    ids = {r["state_id"] for r in summary.numbers.get("arch_runs", [])}
    all_dbl = _items(runs, [c for c in cases if c["state_id"] in ids])
    if all_dbl:
        out += _timeline(all_dbl, fig_dir, "arch_timeline")
    return out
