"""The interface every scenario's analysis module implements, and where to find them.

``analysis/<scenario>.py`` is pure code (no globbing, no writing, no figure imports)::

    PAPER = {name: PaperValue | PaperRange | PaperClaim}   # analysis.paper
    HEADLINES = (Headline(key, label, unit), ...)          # the per-run numbers
    def analyze_run(run: io.RunRecord) -> dict             # one run -> its numbers
    def summarize(cases: list[dict]) -> Summary            # every case -> summary + rows
    STUDIES = {name: Study(...)}                           # optional

``analyze_run`` returns one flat dict per run, the same shape for every scenario:
the headline keys of :data:`HEADLINES` (float or None) plus whatever ``summarize``
and the figures need (JSON-safe numbers, strings, lists).  It always holds
``state_id``, ``level``, ``cpu_time_s`` and ``particle_steps`` (added by
:func:`run_basics` if the module does not set them).

The figures module of a scenario has ``draw(fig_dir, runs, cases, summary) -> list of
paths`` (and ``draw_study(name, fig_dir, runs, data)`` for its studies);
:mod:`analysis.pipeline` calls everything in order.
"""
from __future__ import annotations

import importlib
import importlib.util
import pkgutil
from dataclasses import dataclass, field
from typing import Callable

from analysis import paper as paper_mod


@dataclass(frozen=True)
class Headline:
    """A per-run number that sums up a run (the speed-against-error sweeps compare them).

    key : the ``analyze_run`` key; label : what it is; unit : its unit.
    in_max : counted in a sweep row's largest error; ``why_not_in_max`` says why not.
    """

    key: str
    label: str
    unit: str
    in_max: bool = True
    why_not_in_max: str = ""

    def __post_init__(self):
        if not self.in_max and not self.why_not_in_max:
            raise ValueError(f"Headline {self.key!r}: in_max=False needs why_not_in_max")


@dataclass
class Summary:
    """What ``summarize`` returns: ``numbers`` (merged into summary.json; keep every key
    a user may already read) and ``report`` (rows made by :func:`analysis.paper.row`)."""

    numbers: dict
    report: list = field(default_factory=list)


@dataclass(frozen=True)
class Study:
    """A study beyond a level's table (its own table, run on demand; its measured
    summary kept in ``docs/studies/<scenario>_<name>.json``).

    title : one line for the report.
    required_keys : keys its summary must hold (an incomplete one is refused).
    report_rows : summary dict -> report rows for the scenario's table (optional).
    section : summary dict -> Markdown lines for the report (optional).
    build : list of run records (the complete runs of the study's table in a results
        folder) -> summary dict; pure (optional: a study that is only stored has none).
    """

    title: str
    required_keys: tuple = ()
    report_rows: Callable | None = None
    section: Callable | None = None
    build: Callable | None = None


REQUIRED = ("PAPER", "HEADLINES", "analyze_run", "summarize")


def check_module(mod, name: str):
    """Refuse an analysis module that does not implement the interface."""
    missing = [a for a in REQUIRED if not hasattr(mod, a)]
    if missing:
        raise ValueError(f"analysis/{name}.py: lacks {missing} (the scenario interface: {', '.join(REQUIRED)})")
    paper_mod.check_paper_table(mod.PAPER, f"analysis/{name}.py")
    for h in mod.HEADLINES:
        if not isinstance(h, Headline):
            raise ValueError(f"analysis/{name}.py: HEADLINES holds a {type(h).__name__}, not a Headline")
    for k, s in getattr(mod, "STUDIES", {}).items():
        if not isinstance(s, Study):
            raise ValueError(f"analysis/{name}.py: STUDIES[{k!r}] is not a Study")
    return mod


def analysis_module(name: str):
    """The analysis module of scenario ``name`` (checked), or None when it has none."""
    mod_name = f"analysis.{name}"
    if importlib.util.find_spec(mod_name) is None:
        return None
    return check_module(importlib.import_module(mod_name), name)


def global_studies() -> dict:
    """Studies not tied to a scenario: ``STUDIES`` of every ``analysis`` module that is
    not a scenario's (e.g. the fractional solver's benchmark); {name: (module name, Study)}."""
    from silolib.params import scenarios
    import analysis
    own = set(scenarios())
    out = {}
    for info in sorted(pkgutil.iter_modules(analysis.__path__), key=lambda i: i.name):
        if info.name in own or info.ispkg or info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"analysis.{info.name}")
        for k, s in getattr(mod, "STUDIES", {}).items():
            if isinstance(s, Study):
                out[k] = (info.name, s)
    return out


def run_basics(run) -> dict:
    """The keys every case holds: state_id, level, cpu_time_s, particle_steps."""
    a = run.attrs
    return dict(state_id=run.state_id, level=run.settings.get("level", "?"),
                cpu_time_s=float(a.get("cpu_time_s", 0.0)), particle_steps=float(a.get("particle_steps", 0.0)))


def headline_numbers(mod, case: dict) -> dict:
    """The headline keys of one case, as finite floats or None."""
    return {h.key: paper_mod.finite_number(case.get(h.key)) for h in mod.HEADLINES}
