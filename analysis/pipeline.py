"""The one analysis loop, the same for every scenario and study.

For a scenario ``s`` with an analysis module (:mod:`analysis.scenario` describes the
interface)::

    completed runs of OUT/s/runs  ->  analyze_run(run) per run  ->  summarize(cases)
      -> the studies' report rows (results folder or docs/studies)  ->  figures.s.draw
      -> OUT/s/summary.json (numbers + report rows + costs summed once + figure paths)

A study (``STUDIES`` of an analysis module) is built from the runs of its own table
(``yade_scripts/tables/<scenario>.<study>.table``) by :func:`build_study`, written to
``OUT/<scenario>/<study>_study.json`` and, on request, kept in ``docs/studies/``.
Nothing here names a scenario.
"""
from __future__ import annotations

import os

from analysis import io, paper, scenario as api
from silolib.params import params_for_level, scenarios
from silolib.tables import RUN_COLUMNS, level_table, read_table, study_table

STUDY_STORE = "studies"   # docs/studies/<scenario>_<study>.json


def _level_text(levels) -> str:
    levels = sorted(set(levels))
    return levels[0] if len(levels) == 1 else "mixed:" + ",".join(levels)


def costs(runs) -> dict:
    """CPU s, particle-steps and particle-steps per CPU s summed over ``runs`` (run files' attributes)."""
    cpu = float(sum(float(r.attrs.get("cpu_time_s", 0.0)) for r in runs))
    steps = float(sum(float(r.attrs.get("particle_steps", 0.0)) for r in runs))
    return dict(n_runs=len(runs), cpu_time_s=cpu, particle_steps=steps,
                particle_steps_per_s=steps / cpu if cpu > 0 else None,
                levels=sorted({r.settings.get("level", "?") for r in runs}))


def cases_of(mod, runs) -> list:
    """``analyze_run`` of every run, with the keys every case holds (:func:`api.run_basics`)."""
    out = []
    for r in runs:
        c = dict(api.run_basics(r))
        c.update(mod.analyze_run(r))
        out.append(c)
    return out


def figure_module(name: str):
    """``analysis.figures.<name>`` or None (only this module and the figures import figures)."""
    import importlib
    import importlib.util
    mod_name = f"analysis.figures.{name}"
    if importlib.util.find_spec(mod_name) is None:
        return None
    return importlib.import_module(mod_name)


# ---- studies ---------------------------------------------------------------------------------

def stored_study_path(scenario: str, study: str) -> str:
    return os.path.join(io.stored_dir(STUDY_STORE), f"{scenario}_{study}.json")


def load_study(out_root: str, scenario: str, name: str, study: api.Study):
    """A study's summary from this results folder, else its stored measured copy in
    docs/studies (``source`` says which); None when neither exists.  ValueError naming
    the file when one is unreadable or incomplete."""
    here = io.study_path(out_root, scenario, name)
    if os.path.exists(here):
        s = io.read_summary_json(here, scenario, study.required_keys)
        s["source"] = "this results folder"
        return s
    stored = stored_study_path(scenario, name)
    s = io.read_summary_json(stored, scenario, study.required_keys)
    if s is not None:
        s["source"] = (f"docs/{STUDY_STORE}/{scenario}_{name}.json (measured {s.get('stored_on', '?')}, "
                       f"commit {s.get('stored_commit', '?')}; its run files are not in this results folder)")
    return s


def study_state_ids(scenario: str, name: str) -> list:
    """state_ids of the rows of the study's table (each row at its own ``level`` column)."""
    path = study_table(scenario, name)
    if not os.path.exists(path):
        raise ValueError(f"study {scenario}.{name}: no table {path}")
    _, rows, numbers = read_table(path)
    ids = []
    for row, line in zip(rows, numbers):
        level = row.get("level")
        if level is None:
            raise ValueError(f"table {path}:{line}: a study table needs a level column")
        phys = {k: v for k, v in row.items() if not k.startswith("!") and k not in RUN_COLUMNS}
        try:
            ids.append(params_for_level(scenario, level, phys).state_id)
        except ValueError as e:
            raise ValueError(f"table {path}:{line}: {e}") from None
    return ids


def build_study(out_root: str, scenario: str, name: str) -> dict:
    """Build the study ``name`` of ``scenario`` from the completed runs of its table in
    this results folder; writes ``<study>_study.json`` and the study's figures."""
    mod = api.analysis_module(scenario)
    studies = getattr(mod, "STUDIES", {}) if mod is not None else {}
    if name not in studies or studies[name].build is None:
        raise ValueError(f"--study: {scenario} has no study {name!r} that can be built; "
                         f"it has {sorted(k for k, s in studies.items() if s.build) or 'none'}")
    study = studies[name]
    wanted = set(study_state_ids(scenario, name))
    runs = [r for r in io.completed_runs(out_root, scenario) if r.state_id in wanted]
    if not runs:
        raise io.RunFileError(f"{io.run_dir(out_root, scenario)}: no completed run of the {name} study's table")
    data = dict(study.build(runs))
    data.update(scenario=scenario, study=name, nproc=os.cpu_count(),
                missing_rows=len(wanted - {r.state_id for r in runs}))
    data.setdefault("cpu_time_s", costs(runs)["cpu_time_s"])
    figs = figure_module(scenario)
    draw = getattr(figs, "draw_study", None) if figs is not None else None
    if draw is not None:
        fig_dir = io.figure_dir(out_root, scenario)
        os.makedirs(fig_dir, exist_ok=True)
        paths = draw(name, fig_dir, runs, data) or []
        data["figures"] = [os.path.relpath(p, out_root) for p in paths]
    io.write_json(io.study_path(out_root, scenario, name), io.json_safe(data))
    return data


def store_study(out_root: str, scenario: str, name: str, stored_on: str, commit: str) -> str:
    """Keep this results folder's study summary in the repository (docs/studies)."""
    mod = api.analysis_module(scenario)
    study = getattr(mod, "STUDIES", {}).get(name) if mod is not None else None
    if study is None:
        raise ValueError(f"--store-study: {scenario} has no study {name!r}")
    s = io.read_summary_json(io.study_path(out_root, scenario, name), scenario, study.required_keys)
    if s is None:
        raise ValueError(f"{io.study_path(out_root, scenario, name)}: no {name} study in this results folder")
    s.update(stored_on=stored_on, stored_commit=commit)
    s.pop("figures", None)
    target = stored_study_path(scenario, name)
    os.makedirs(os.path.dirname(target), exist_ok=True)
    return io.write_json(target, io.json_safe(s))


def study_report_rows(out_root: str, scenario: str, mod) -> list:
    rows = []
    for name, study in getattr(mod, "STUDIES", {}).items():
        if study.report_rows is None:
            continue
        data = load_study(out_root, scenario, name, study)
        if data is not None:
            rows += study.report_rows(data)
    return rows


# ---- one scenario -------------------------------------------------------------------------------

def analyze_scenario(out_root: str, scenario: str) -> dict | None:
    """Analyse every completed run of ``scenario`` and write its summary.json (see the
    module docstring); returns the summary, or None when the scenario has no analysis
    module or no completed run (a stale summary.json is then removed)."""
    mod = api.analysis_module(scenario)
    target = io.summary_path(out_root, scenario)
    runs = io.completed_runs(out_root, scenario)
    if mod is None or not runs:
        if os.path.exists(target):
            os.unlink(target)      # derived data: never leave the summary of other runs behind
        return None
    cases = cases_of(mod, runs)
    summary = mod.summarize(cases)
    report = list(summary.report) + study_report_rows(out_root, scenario, mod)
    paper.check_rows(report, f"analysis/{scenario}.py summarize")
    fig_dir = io.figure_dir(out_root, scenario)
    os.makedirs(fig_dir, exist_ok=True)
    from analysis.figures import common as common_figures
    paths = list(common_figures.draw_discharge_overview(fig_dir, runs, scenario))
    figs = figure_module(scenario)
    if figs is not None and hasattr(figs, "draw"):
        paths += list(figs.draw(fig_dir, runs, cases, summary) or [])
    c = costs(runs)
    out = dict(summary.numbers)
    out.update(scenario=scenario, level=_level_text(c["levels"]), cpu_time_s=c["cpu_time_s"],
               particle_steps_per_s=c["particle_steps_per_s"], n_runs=c["n_runs"], nproc=os.cpu_count(),
               figures=[os.path.relpath(p, out_root) for p in paths if p.endswith(".png")],
               headlines=[dict(key=h.key, label=h.label, unit=h.unit) for h in mod.HEADLINES],
               report=report)
    out = io.json_safe(out)
    io.write_json(target, out)
    return out


def speed_against_error(out_root: str, scenario: str, table: str | None = None, sweep_root: str | None = None):
    """The scenario's speed-against-error summary with its figure: from this folder's
    sweep runs when it has any, else from the stored measured summary; None when
    neither exists.  Returns (summary or None, "runs" | "stored" | None)."""
    from analysis import speed_error
    from analysis.figures import speed_error as fig
    res = speed_error.analyze(out_root, scenario, table, sweep_root, draw=fig.draw)
    if res is not None:
        return res, "runs"
    res = speed_error.from_stored(out_root, scenario, draw=fig.draw)
    return res, ("stored" if res is not None else None)


def load_summary(out_root: str, scenario: str) -> dict | None:
    """The scenario's summary.json, checked; None when it does not exist."""
    path = io.summary_path(out_root, scenario)
    s = io.read_summary_json(path, scenario, ("level", "report"))
    if s is not None:
        paper.check_rows(s["report"], path)
    return s


def global_study_sections(out_root: str) -> list:
    """(title, Markdown lines, figure paths) of every study not tied to a scenario, its
    figures drawn into ``OUT/<study>/``."""
    out = []
    for name, (mod_name, study) in api.global_studies().items():
        fig_dir = os.path.join(out_root, name)
        os.makedirs(fig_dir, exist_ok=True)
        figs = figure_module(mod_name)
        paths = []
        if figs is not None and hasattr(figs, "draw_study"):
            paths = [os.path.relpath(p, out_root) for p in figs.draw_study(name, fig_dir, [], None) or []
                     if p.endswith(".png")]
        lines = study.section(None) if study.section is not None else []
        out.append((study.title, lines, paths))
    return out


def analyze_all(out_root: str, names=None) -> list:
    """Every scenario's analysis (or ``names``); returns the errors as text (one
    scenario's failure does not stop the others)."""
    errors = []
    for s in names or scenarios():
        try:
            analyze_scenario(out_root, s)
        except Exception as e:   # report and go on with the others
            errors.append(f"{s}: {type(e).__name__}: {e}")
    return errors


# ---- the reference level's summary, kept beside the quick numbers --------------------------

REFERENCE_LEVEL = "reference"


def stored_reference_path(scenario: str) -> str:
    return os.path.join(io.stored_dir(STUDY_STORE), f"{scenario}_{REFERENCE_LEVEL}.json")


def store_reference(out_root: str, scenario: str, stored_on: str, commit: str) -> str:
    """Keep this results folder's reference-level summary.json (numbers and report rows)
    in ``docs/studies/<scenario>_reference.json`` so that a quick report can show it."""
    s = load_summary(out_root, scenario)
    if s is None or s["level"] != REFERENCE_LEVEL:
        raise ValueError(f"{io.summary_path(out_root, scenario)}: no {REFERENCE_LEVEL}-level summary to store "
                         f"(found level {None if s is None else s['level']!r})")
    table = level_table(scenario, REFERENCE_LEVEL)
    n_rows = len(read_table(table)[1]) if os.path.exists(table) else None
    # a reference run stopped before its table's last row is stored as what it is: partial
    s = dict(s, stored_on=stored_on, stored_commit=commit, table_rows=n_rows)
    s.pop("figures", None)
    target = stored_reference_path(scenario)
    os.makedirs(os.path.dirname(target), exist_ok=True)
    return io.write_json(target, io.json_safe(s))


def load_reference(out_root: str, scenario: str):
    """The reference-level summary to show beside this folder's numbers: this folder's
    own when it ran the reference level, else the stored measured copy; None when
    neither exists (``source`` says which)."""
    here = load_summary(out_root, scenario)
    if here is not None and here["level"] == REFERENCE_LEVEL:
        return dict(here, source="this results folder")
    path = stored_reference_path(scenario)
    s = io.read_summary_json(path, scenario, ("level", "report"))
    if s is None:
        return None
    paper.check_rows(s["report"], path)
    partial = ""
    if s.get("table_rows") and s.get("n_runs") is not None and s["n_runs"] < s["table_rows"]:
        partial = f"; partial: {s['n_runs']} of the table's {s['table_rows']} rows run"
    s["source"] = (f"docs/{STUDY_STORE}/{scenario}_{REFERENCE_LEVEL}.json (measured {s.get('stored_on', '?')}, "
                   f"commit {s.get('stored_commit', '?')}{partial})")
    return s
