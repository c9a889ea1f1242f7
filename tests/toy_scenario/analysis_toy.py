"""Toy analysis (tests only): the distance fallen against g t^2 / 2."""
import numpy as np

from analysis import paper
from analysis.scenario import Headline, Summary
from silolib.constants import GRAVITY

PAPER = {"gravity": paper.PaperValue(value=GRAVITY, unit="m/s^2", source="free fall from rest",
                                     tolerance_rel=0.01, reason="explicit integration at dt = 1e-4 s")}
HEADLINES = (Headline("gravity_m_s2", "2 (h0 - h) / t^2 of the last sample", "m/s^2"),)


def analyze_run(run) -> dict:
    t, h = run.time, run.series("mean_height")
    h0 = float(run.attrs["drop_height_m"])
    return dict(gravity_m_s2=2.0 * (h0 - float(h[-1])) / float(t[-1]) ** 2, n_samples=int(len(h)))


def summarize(cases) -> Summary:
    g = float(np.mean([c["gravity_m_s2"] for c in cases]))
    return Summary(numbers=dict(gravity_m_s2=g),
                   report=[paper.row("acceleration of the falling spheres [m/s^2]", PAPER["gravity"], g,
                                     headline="gravity")])
