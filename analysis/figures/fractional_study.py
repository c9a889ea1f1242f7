"""Figure of the fractional-oscillator study: the solution family (seed 000, Fig. 3 shapes)."""
from __future__ import annotations

from analysis.figures import fractional


def draw_study(name, fig_dir, runs, data) -> list:
    """The solution family into ``fig_dir`` (CSV, then the PNG from it)."""
    return fractional.draw_solution_family(fig_dir)
