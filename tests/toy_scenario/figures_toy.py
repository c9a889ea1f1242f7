"""Toy figure: the mean height against time (CSV first, PNG from the CSV)."""
import os

from analysis import io
from analysis.figures.common import pyplot, save_png


def draw(fig_dir, runs, cases, summary) -> list:
    r = runs[0]
    csv = io.write_csv(os.path.join(fig_dir, "toy_height.csv"),
                       {"t": r.time, "h": r.series("mean_height")}, {"t": "s", "h": "m"})
    d = io.read_csv(csv)
    fig, ax = pyplot().subplots()
    ax.plot(d["t"], d["h"])
    return [csv, save_png(fig, os.path.join(fig_dir, "toy_height.png"))]
