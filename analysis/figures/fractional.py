"""Figure: family of fractional-oscillator solutions (shapes of the paper's Fig. 3).

Blaszczyk, Kotela & Leszczynski, Fig. 3: bed height over nondimensional time
t* = t/T for mass flow (α → 1, λ → 0), irregular flow and blockade (α = 0.58,
λ = 2.1).  :func:`draw_solution_family` computes h(t*)/h_bed for a grid of (α, λ),
stores the curves as CSV and then draws the PNG from that CSV only.
"""
from __future__ import annotations

import csv
import os

import numpy as np

from .. import fractional, io

#: Orders and nondimensional λ of the family (α = 1, λ = 0: mass flow; α = 0.58,
#: λ = 2.1: the paper's blockade point).
FAMILY_ALPHAS = (1.0, 0.9, 0.75, 0.58)
FAMILY_LAMBDAS = (0.0, 0.5, 2.1)
#: Time steps of each solution.
FAMILY_N = 1000
CSV_NAME = "fractional_solution_family.csv"
PNG_NAME = "fractional_solution_family.png"
CSV_COLUMNS = ("alpha", "lam", "t_star", "h_over_h_bed")


def write_solution_family_csv(path, alphas=FAMILY_ALPHAS, lambdas=FAMILY_LAMBDAS,
                              n=FAMILY_N):
    """Solve the family and write it as long-format CSV (written to a temporary file
    and renamed).

    Parameters
    ----------
    path : str or os.PathLike
        Final CSV path.
    alphas, lambdas : sequence of float
        Orders α [-] and nondimensional λ [-].
    n : int
        Time steps of each solution.

    Returns
    -------
    str
        The CSV path.  Columns: alpha [-], lam [-], t_star [-], h_over_h_bed [-].
    """
    path = os.fspath(path)
    with io.atomic_write(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for lam in lambdas:
            for alpha in alphas:
                t, h = fractional.solve_oscillator(alpha, lam, n, T=1.0, h_bed=1.0)
                for ti, hi in zip(t, h):
                    w.writerow((repr(float(alpha)), repr(float(lam)),
                                repr(float(ti)), repr(float(hi))))
    return path


def read_solution_family_csv(path):
    """Read the CSV written by :func:`write_solution_family_csv`.

    Returns
    -------
    dict
        Column name → numpy array.
    """
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = tuple(rows[0])
    if header != CSV_COLUMNS:
        raise ValueError(f"path: unexpected columns {header}, expected {CSV_COLUMNS}")
    data = np.array(rows[1:], dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def draw_solution_family_png(csv_path, png_path):
    """Draw the PNG from the stored CSV only (temporary name, then renamed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    d = read_solution_family_csv(csv_path)
    lambdas = sorted(set(d["lam"].tolist()))
    alphas = sorted(set(d["alpha"].tolist()), reverse=True)
    fig = Figure(figsize=(4.0 * len(lambdas), 3.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(lambdas), sharey=True, squeeze=False)[0]
    for ax, lam in zip(axes, lambdas):
        for alpha in alphas:
            m = (d["lam"] == lam) & (d["alpha"] == alpha)
            ax.plot(d["t_star"][m], d["h_over_h_bed"][m], label=f"α = {alpha:g}")
        ax.set_title(f"λ = {lam:g}")
        ax.set_xlabel("t* = t / T [-]")
        ax.set_xlim(0.0, 1.0)
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("h / h_bed [-]")
    axes[0].legend(loc="upper right", fontsize="small")
    png_path = os.fspath(png_path)
    with io.atomic_write(png_path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    return png_path


def draw_solution_family(out_dir):
    """Compute the solution family, write it as CSV, then draw the PNG from the CSV.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Existing output directory.

    Returns
    -------
    list of str
        [CSV path, PNG path] (``fractional_solution_family.csv`` / ``.png``).
    """
    out_dir = os.fspath(out_dir)
    if not os.path.isdir(out_dir):
        raise ValueError(f"out_dir: not a directory: {out_dir!r}")
    csv_path = write_solution_family_csv(os.path.join(out_dir, CSV_NAME))
    png_path = draw_solution_family_png(csv_path, os.path.join(out_dir, PNG_NAME))
    return [csv_path, png_path]
