"""Speed against error: CPU time and headline error of every row of a sweep table.

A sweep table ``yade_scripts/tables/<scenario>.sweep.table`` lists settings of the
knobs that trade cost for accuracy (grain count or coarse-graining factor, time-step
fraction, contact stiffness, slice depth), one row each, with a ``sweep_role``:
``reference`` (the finest setting run; errors are measured against it), ``quick`` /
``full`` (the rows that are those levels' settings) or ``variant``.  Its runs are
stored apart from the level runs, in ``<sweep_root>/<scenario>/runs/<state_id>.h5``.

Per row: the CPU time of its run [s] (``cpu_time_s`` of the run file), the headline
numbers of that one run (the scenario's ``HEADLINES``, from its ``analyze_run``),
their relative errors against the reference row's,

    e_k = (x_k − x_k,ref) / |x_k,ref|,

and the largest |e_k| over the headlines (those with ``in_max=False`` are shown but
not counted).  The Pareto front is the set of rows not
dominated in (CPU s, max |e|): no other row is at most as expensive *and* at most as
wrong, and better in one of the two.  A row's error includes the realisation noise
of a DEM run (a different setting is a different packing), so differences of the
size of the seed-to-seed scatter do not measure a setting's error.

:func:`analyze` writes ``<out_root>/<scenario>/speed_error.json`` and the figure
``<out_root>/<scenario>/figures/speed_error.{csv,png}``.
"""
from __future__ import annotations

import os

import numpy as np

from analysis import io, scenario as api
from analysis.paper import finite_number as _number
from silolib.params import params_for_level
from silolib.tables import read_sweep_table, sweep_table


# ---- one run -> headline numbers ---------------------------------------------------------

def _module(scenario: str):
    mod = api.analysis_module(scenario)
    if mod is None:
        raise ValueError(f"scenario: {scenario!r} has no analysis module (analysis/{scenario}.py)")
    return mod


def headline_list(scenario: str) -> list:
    """[key, label, unit] of the scenario's headlines (its ``HEADLINES``)."""
    return [[h.key, h.label, h.unit] for h in _module(scenario).HEADLINES]


def not_in_max(scenario: str) -> dict:
    """{key: why} of the headlines shown but left out of a row's largest error."""
    return {h.key: h.why_not_in_max for h in _module(scenario).HEADLINES if not h.in_max}


def headlines(scenario: str, rec) -> dict:
    """Headline numbers (the scenario's ``HEADLINES`` keys -> float or None) of one run
    record, from the scenario's own ``analyze_run``."""
    mod = _module(scenario)
    if rec.scenario != scenario:
        raise ValueError(f"{rec.path or 'run'}: run of scenario {rec.scenario!r}, expected {scenario!r}")
    case = dict(api.run_basics(rec))
    case.update(mod.analyze_run(rec))
    return api.headline_numbers(mod, case)


# ---- pure functions on numbers --------------------------------------------------------------

def relative_error(value, reference):
    """(value − reference) / |reference| [1]; None when either is missing, not finite,
    or the reference is 0 (no relative error defined)."""
    v, r = _number(value), _number(reference)
    if v is None or r is None or r == 0.0:
        return None
    return (v - r) / abs(r)


def relative_errors(values: dict, reference: dict, keys) -> dict:
    """Relative error of each headline ``keys`` of ``values`` against ``reference``."""
    return {k: relative_error(values.get(k), reference.get(k)) for k in keys}


def max_abs_error(errors: dict, exclude=()):
    """Largest |error| over the defined errors (keys in ``exclude`` left out); None if
    none is defined."""
    defined = [abs(e) for k, e in errors.items() if e is not None and k not in exclude]
    return max(defined) if defined else None


def pareto_front(cost, error) -> list:
    """Indices of the points not dominated in (cost, error), both to be minimised,
    sorted by cost.  Point i is dominated when some j has cost_j <= cost_i and
    error_j <= error_i with at least one strict.  Points with a missing or non-finite
    coordinate are on no front.  Equal points are all kept."""
    c = [_number(x) for x in cost]
    e = [_number(x) for x in error]
    if len(c) != len(e):
        raise ValueError(f"pareto_front: {len(c)} costs for {len(e)} errors")
    ok = [i for i in range(len(c)) if c[i] is not None and e[i] is not None]
    front = []
    for i in ok:
        dominated = any(c[j] <= c[i] and e[j] <= e[i] and (c[j] < c[i] or e[j] < e[i]) for j in ok)
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: (c[i], e[i]))


def summarise(scenario: str, rows: list) -> dict:
    """Speed-against-error summary of a sweep.

    Parameters
    ----------
    scenario : str
    rows : list of dict
        one per sweep row: ``description``, ``roles`` (tuple), ``level``, ``state_id``,
        ``scenario`` (of its run, None if not run), ``cpu_time_s`` [s] (None if not run)
        and ``headlines`` (dict key -> float or None; None if not run).

    Returns
    -------
    dict with ``rows`` (each with ``errors``, ``max_abs_error``, ``on_front``,
    ``speedup_vs_reference``), ``front`` (descriptions, by cost), ``reference``,
    ``quick``, ``full`` (descriptions or None), ``headlines`` ([key, label, unit]),
    ``not_in_max`` (headlines left out of the max |error|, with the reason, from the
    scenario's ``HEADLINES``) and ``n_rows_run``.

    Raises
    ------
    ValueError
        no (or more than one) reference row, the reference row not run, or a row whose
        run belongs to another scenario.
    """
    heads = headline_list(scenario)
    keys = [k for k, _, _ in heads]
    excluded = not_in_max(scenario)
    refs = [r for r in rows if "reference" in r["roles"]]
    if len(refs) != 1:
        raise ValueError(f"{scenario} sweep: needs exactly one reference row, found {len(refs)}")
    for r in rows:
        if r.get("scenario") not in (None, scenario):
            raise ValueError(f"{scenario} sweep: row {r['description']!r} has a run of scenario "
                             f"{r['scenario']!r}")
    ref = refs[0]
    if ref.get("headlines") is None or _number(ref.get("cpu_time_s")) is None:
        raise ValueError(f"{scenario} sweep: the reference row {ref['description']!r} has no complete run "
                         "stored (errors are measured against it: run it first)")
    out_rows = []
    for r in rows:
        run = r.get("headlines") is not None and _number(r.get("cpu_time_s")) is not None
        errs = relative_errors(r["headlines"], ref["headlines"], keys) if run else {k: None for k in keys}
        cpu = _number(r.get("cpu_time_s")) if run else None
        out_rows.append(dict(description=r["description"], roles=list(r["roles"]), level=r["level"],
                             state_id=r["state_id"], run=run, cpu_time_s=cpu,
                             headlines=dict(r["headlines"]) if run else None, errors=errs,
                             max_abs_error=max_abs_error(errs, excluded) if run else None,
                             speedup_vs_reference=(ref["cpu_time_s"] / cpu) if cpu else None))
    front = pareto_front([r["cpu_time_s"] for r in out_rows], [r["max_abs_error"] for r in out_rows])
    for i, r in enumerate(out_rows):
        r["on_front"] = i in front

    def role(name):
        sel = [r["description"] for r in out_rows if name in r["roles"]]
        return sel[0] if sel else None

    return dict(scenario=scenario, headlines=heads, rows=out_rows,
                front=[out_rows[i]["description"] for i in front], reference=ref["description"],
                quick=role("quick"), full=role("full"), n_rows_run=sum(r["run"] for r in out_rows),
                not_in_max=dict(excluded),
                error_definition="(x - x_ref) / |x_ref| per headline; max |.| over the headlines; "
                                 "includes the realisation noise of one DEM run per row")


# ---- files -------------------------------------------------------------------------------------

def collect(scenario: str, table: str, sweep_root: str) -> list:
    """The rows of sweep ``table`` with their stored runs' CPU time and headlines.

    A row whose run file is missing or not marked complete counts as not run; a file
    of another scenario, another state_id or another level than its row is refused
    (ValueError naming it).  The table's rows are checked against the scenario's
    parameter set (a misspelt column or a value out of range is refused)."""
    rows = []
    for row in read_sweep_table(table):
        try:
            params = params_for_level(scenario, row["level"], row["params"])
        except ValueError as e:
            raise ValueError(f"sweep table {table}:{row['line']} ({scenario}): {e}") from None
        path = io.run_path(sweep_root, scenario, params.state_id)
        item = dict(description=row["description"], roles=row["roles"], level=row["level"],
                    state_id=params.state_id, scenario=None, cpu_time_s=None, headlines=None, path=path)
        if os.path.exists(path):
            try:
                rec = io.read_run(path, scenario=scenario)
            except io.RunFileError as e:
                if "not marked completed" not in str(e):
                    raise ValueError(str(e)) from None
                rec = None
            if rec is not None:
                if rec.state_id != params.state_id:
                    raise ValueError(f"{path}: run of state_id {rec.state_id}, row "
                                     f"{row['description']!r} has {params.state_id}")
                if rec.settings.get("level") != row["level"]:
                    raise ValueError(f"{path}: run at level {rec.settings.get('level')!r}, row "
                                     f"{row['description']!r} asks for {row['level']!r}")
                item.update(scenario=rec.scenario, cpu_time_s=float(rec.attrs["cpu_time_s"]),
                            headlines=headlines(scenario, rec),
                            particle_steps_per_s=_number(rec.attrs.get("particle_steps_per_s")))
        rows.append(item)
    return rows


def analyze(out_root: str, scenario: str, table: str | None = None, sweep_root: str | None = None,
            draw=None):
    """Speed against error of ``scenario`` from the stored runs of its sweep ``table``
    (default ``yade_scripts/tables/<scenario>.sweep.table``) under ``sweep_root``
    (default :func:`io.sweep_dir`): writes ``out_root/<scenario>/speed_error.json`` (and
    the figure, when ``draw(result, fig_dir) -> paths`` is given: the pipeline passes
    ``analysis.figures.speed_error.draw``), returns the summary; None (and no file; an
    older one is removed) when no row of the sweep has a stored run."""
    sweep_root = sweep_root or io.sweep_dir(out_root)
    table = table or sweep_table(scenario)
    target = io.speed_error_path(out_root, scenario)
    if os.path.exists(target):
        os.unlink(target)          # derived data: never leave a summary of other runs behind
    rows = collect(scenario, table, sweep_root)
    if not any(r["headlines"] is not None for r in rows):
        return None
    result = summarise(scenario, rows)
    for r, src in zip(result["rows"], rows):
        r["particle_steps_per_s"] = src.get("particle_steps_per_s")
    result["table"] = os.path.relpath(table, io.repo_root())
    result["nproc"] = os.cpu_count()
    return _publish(out_root, scenario, result, draw)


def _publish(out_root: str, scenario: str, result: dict, draw=None) -> dict:
    """Draw the front of ``result`` into ``out_root/<scenario>/figures`` (when ``draw``
    is given) and write it as ``out_root/<scenario>/speed_error.json``; returns it with
    its figure paths."""
    paths = []
    if draw is not None:
        fig_dir = io.figure_dir(out_root, scenario)
        os.makedirs(fig_dir, exist_ok=True)
        paths = draw(result, fig_dir)
    result["figures"] = [os.path.relpath(p, out_root) for p in paths if p.endswith(".png")]
    io.write_json(io.speed_error_path(out_root, scenario), io.json_safe(result))
    return result


SUMMARY_KEYS = ("rows", "front", "reference", "headlines")   # required in every speed_error.json
#: A stored summary may also hold ``findings``: [{"title": str, "text": str, "source": str}],
#: the conclusions of the scenario's speed-against-error studies (benchmarks/, docs/<s>.md),
#: which the report shows under the sweep; :func:`store` keeps them when it re-stores the rows.
FINDING_KEYS = ("title", "text", "source")


def check_findings(result: dict, where: str) -> list:
    """The ``findings`` of a speed-against-error summary, checked ([] when absent)."""
    items = result.get("findings", [])
    if not isinstance(items, list):
        raise ValueError(f"{where}: 'findings' must be a list")
    for i, f in enumerate(items):
        missing = [k for k in FINDING_KEYS if not isinstance(f, dict) or k not in f]
        if missing:
            raise ValueError(f"{where}: finding {i} lacks {missing}")
    return items
STORED_DIR = os.path.join("docs", "speed_error")   # measured sweep summaries kept in the repository


def stored_path(scenario: str) -> str:
    return os.path.join(io.stored_dir("speed_error"), f"{scenario}.json")


def from_stored(out_root: str, scenario: str, draw=None):
    """When this results folder has no sweep runs of ``scenario``: the measured sweep
    summary kept in ``docs/speed_error/<scenario>.json`` (written by ``store``), marked
    with its origin, copied to ``out_root/<scenario>/speed_error.json`` with its figure
    redrawn from its rows.  None when no stored summary exists."""
    src = stored_path(scenario)
    result = io.read_summary_json(src, scenario, SUMMARY_KEYS, scenario_key_required=True)
    if result is None:
        return None
    result["source"] = (f"{os.path.join(STORED_DIR, scenario + '.json')} (measured {result.get('stored_on', '?')}, "
                        f"commit {result.get('stored_commit', '?')}; its run files are not in this results folder)")
    return _publish(out_root, scenario, result, draw)


def store(out_root: str, scenario: str, stored_on: str, commit: str) -> str:
    """Keep the speed-against-error summary computed from this results folder's sweep
    runs in the repository (``docs/speed_error/<scenario>.json``)."""
    result = load(out_root, scenario)
    if result is None or result.get("source"):
        raise ValueError(f"{scenario}: no speed-against-error summary computed from sweep runs in {out_root}")
    result = dict(result, stored_on=stored_on, stored_commit=commit)
    result.pop("figures", None)
    target = stored_path(scenario)
    old = io.read_summary_json(target, scenario, (), scenario_key_required=True) if os.path.exists(target) else None
    if old is not None and "findings" in old:
        result["findings"] = old["findings"]   # the written conclusions of the studies are kept
    os.makedirs(os.path.dirname(target), exist_ok=True)
    io.write_json(target, io.json_safe(result))
    return target


def load(out_root: str, scenario: str):
    """The scenario's speed_error.json, checked; None when it does not exist."""
    return io.read_summary_json(io.speed_error_path(out_root, scenario), scenario, SUMMARY_KEYS,
                                scenario_key_required=True)
