"""The fractional oscillator's solver benchmark as a study of its own (not tied to a
scenario): the solution family of seed 000's Fig. 3 shapes
(:mod:`analysis.figures.fractional_study`) and the stored benchmark table that
``benchmarks/fractional.py`` writes (speed and error of the solver, hard cases)."""
from __future__ import annotations

import os

from analysis import io
from analysis.scenario import Study

BENCHMARK_TABLE = os.path.join("benchmarks", "fractional_results.md")


def benchmark_lines(_data=None) -> list:
    """The stored benchmark table (Markdown lines, written by benchmarks/fractional.py)."""
    path = os.path.join(io.repo_root(), BENCHMARK_TABLE)
    if not os.path.exists(path):
        return [f"No stored benchmark ({BENCHMARK_TABLE}); run `/usr/bin/python3 benchmarks/fractional.py`."]
    with open(path) as f:
        return [f"Stored table `{BENCHMARK_TABLE}` (written by `benchmarks/fractional.py`):", ""] + \
            f.read().splitlines()


STUDIES = {
    "fractional": Study(title="analysis.fractional: the fractional oscillator (solution family, solver benchmark)",
                        section=benchmark_lines),
}
