"""Figures every scenario gets: the discharge curves of all its stored runs."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis import discharge, io  # noqa: E402


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend."""
    return plt


def save_png(fig, path: str, tight: bool = False) -> str:
    """Save a figure atomically (temporary name, then rename) and close it."""
    try:
        with io.atomic_write(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png", bbox_inches="tight" if tight else None)
    finally:
        plt.close(fig)
    return path


def finish_figure(fig, ax, png_path: str, *, xlabel: str, ylabel: str, title: str | None = None,
                  title_size: float | None = None, legend: dict | None = None, layout: bool = False,
                  tight: bool = False) -> str:
    """Label the axes ``ax`` of ``fig`` (``xlabel``, ``ylabel`` with their units in
    brackets; ``title`` at ``title_size`` points, matplotlib's size when None), add the
    legend (``legend``: keyword arguments of ``ax.legend``, ``{}`` for its defaults,
    None for no legend), apply ``fig.tight_layout()`` when ``layout``, and save the PNG
    (:func:`save_png`; ``tight``: tight bounding box).  Returns ``png_path``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title, **({} if title_size is None else {"fontsize": title_size}))
    if legend is not None:
        ax.legend(**legend)
    if layout:
        fig.tight_layout()
    return save_png(fig, png_path, tight=tight)


def draw_discharge_overview(fig_dir: str, runs, scenario: str):
    """Discharged mass against time since opening for every run of ``runs`` that logged
    grain exits (fields ``exit_time``, ``exit_mass`` and attribute
    ``outlet_open_time_s``).  Writes ``fig_dir/discharge_overview.csv`` (long format:
    run index, t, m) and the PNG drawn from it.  Returns the paths or [] ."""
    runs = [r for r in runs if "exit_time" in r.fields and "outlet_open_time_s" in r.attrs]
    if not runs:
        return []
    os.makedirs(fig_dir, exist_ok=True)
    cols = {"run": [], "t": [], "m": []}
    labels = []
    for k, r in enumerate(runs):
        t, m = discharge.cumulative_discharge(r.fields["exit_time"].data, r.fields["exit_mass"].data,
                                              r.attrs["outlet_open_time_s"])
        cols["run"] += [k] * len(t)
        cols["t"] += list(t)
        cols["m"] += list(m)
        labels.append(r.state_id[:8])
    csv = io.write_csv(os.path.join(fig_dir, "discharge_overview.csv"),
                       {k: np.asarray(v, float) for k, v in cols.items()},
                       {"t": "s", "m": "kg"})
    data = io.read_csv(csv)
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, lab in enumerate(labels):
        sel = data["run"] == k
        ax.step(data["t"][sel], data["m"][sel], where="post", label=lab)
    png = finish_figure(fig, ax, os.path.join(fig_dir, "discharge_overview.png"),
                        xlabel="time since the outlet opened [s]", ylabel="discharged mass [kg]",
                        title=f"{scenario}: discharge of every stored run",
                        legend=dict(fontsize=7) if len(labels) <= 12 else None)
    return [csv, png]
