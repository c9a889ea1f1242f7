"""Every report row that compares with a paper entry can link to the paragraph of
``docs/<scenario>.md`` that says why: that paragraph starts with ``<a id="why-HEADLINE"></a>``
(analysis/report.py ``doc_anchors``, ``_doc_link``; the report links the rows whose verdict is
"not reproduced" or "not resolved at this level").

The headline keys are collected without running YADE:

* an explicit list per scenario, keyed by every ``headline=`` expression of
  ``analysis/<scenario>.py`` as it is written there (a new or changed expression fails the
  test until it is listed here), with the values it takes at the quick and reference levels
  (``yade_scripts/tables/<scenario>.{quick,reference}.table``) and in the study tables whose
  runs may share a results folder with a level; ``()`` = its rows have no paper value.  A
  literal lists itself; each member of an f-string family must match that f-string;
* the stored summaries that hold headline keys: the smoke baselines of
  ``tests/data/refactor_baseline/`` and the stored study summaries of ``docs/studies/``
  (their report rows are rebuilt here by the study's own ``report_rows``): every row of
  them with a paper value must be in the list;
* the tube study's keys from its table: each row's parameters (as the driver builds them)
  through ``analysis.soybean_silo.tube_study_key``.
"""
import json
import os
import re

import pytest

from analysis import pipeline, report
from analysis import scenario as api

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASELINE = os.path.join(REPO, "tests", "data", "refactor_baseline")
NO_PAPER = ()
MARKER_CHARS = re.compile(r"[A-Za-z0-9_.-]+")
MARKER = re.compile(r'<a id="why-([A-Za-z0-9_.-]+)"></a>')


def _readings():
    gates = ("outlet_plane_instant", "outlet_plane_sliding0.2", "outlet_plane_sliding0.3", "outlet_plane_sliding0.5",
             "hopper_top_instant", "hopper_top_sliding0.3")
    return tuple(f"reading_T_{g}_{d}" for g in gates for d in ("mass_99", "last_grain"))


#: quick and reference wet c/c_max of pea_silo (and the early_warning study's)
_PEA_WET = ("0.06", "0.07", "0.075", "0.08", "0.09", "0.1", "0.25")
#: the wet_box study's boxes other than the 16 mm one with bridges, at the paper's wet cases
_WET_BOX = tuple(f"wet_box_T_c{c}_d{d}" for d in ("30", "16_nofb") for c in ("0.1", "0.25"))
_EQUAL_MASS = ("flat_fastest_equal_mass", "pressure_flat_highest_equal_mass", "pressure_double_lowest_equal_mass",
               "normalised_pressure_double_lowest")
_VIB_D_REF = ("32", "35", "40", "47", "55")


def _tube_study():
    from analysis import soybean_silo as ss
    from silolib.params import params_for_level
    from silolib.tables import RUN_COLUMNS, read_table, study_table
    _, rows, _ = read_table(study_table("soybean_silo", "tube"))
    keys = []
    for row in rows:
        phys = {k: v for k, v in row.items() if not k.startswith("!") and k not in RUN_COLUMNS}
        p = params_for_level("soybean_silo", row["level"], phys)
        grain = max(p.grain_length_m, p.grain_width_m) * p.coarse_grain_factor
        keys.append(ss.tube_study_key(dict(coarse_grain_factor=p.coarse_grain_factor, tubular_filling=p.tubular_filling,
                                           tube_bore_over_grain=p.tube_diameter_m / grain)))
    assert len(set(keys)) == len(keys), f"tube study keys not unique: {keys}"
    return tuple(keys)


HEADLINES = {
    "pea_silo": {
        '"dry_emptying_time"': ("dry_emptying_time",),
        '"beverloo_C"': NO_PAPER,
        # prefix "" (the level's runs), "calibrated_" (runs of the calibrated sweep in the folder),
        # "study_calibrated_" (the calibrated_sweep study's rows)
        'f"{prefix}emptying_time_c{c_rel:g}"': tuple(f"{p}emptying_time_c{c}" for p in
                                                    ("", "calibrated_", "study_calibrated_") for c in ("0.1", "0.25")),
        '"alpha_lambda_c0"': ("alpha_lambda_c0",),
        'f"alpha_c{c_rel:g}"': ("alpha_c1",),
        'f"lambda_c{c_rel:g}"': ("lambda_c1",),
        'f"alpha_lambda_c{c_rel:g}"': tuple(f"alpha_lambda_c{c}" for c in _PEA_WET),
        'f"{prefix}blockade_threshold"': ("blockade_threshold", "calibrated_blockade_threshold",
                                          "study_calibrated_blockade_threshold"),
        'f"{prefix}blockade_at_cmax"': ("blockade_at_cmax", "calibrated_blockade_at_cmax",
                                        "study_calibrated_blockade_at_cmax"),
        '"dry_emptying_time_most_likely"': ("dry_emptying_time_most_likely",),
        'f"alpha_lambda_c0_most_likely_{h}"': ("alpha_lambda_c0_most_likely_free_surface",
                                               "alpha_lambda_c0_most_likely_mass"),
        "_reading_headline(e)": _readings(),
        'f"beverloo_rose_tanaka_{chk[\'bed_datum\']}_{chk[\'bed_height_m\']:g}"': NO_PAPER,
        'f"wall_load_c{cr:g}_d{1e3 * depth:.0f}" + ("" if fb else "_nofb")': NO_PAPER,
        # _wet_box_rows: the thin-box rows at the paper's wet cases (their other c have no paper value)
        "headline": _WET_BOX,
        'f"wet_box_threshold_moves_d{1e3 * depth:.0f}" + ("" if fb else "_nofb")': NO_PAPER,
        '"early_warning"': ("early_warning",),
        # wet_box_study_rows, early_warning_study_rows
        '"study_" + r["headline"]': tuple("study_" + h for h in _WET_BOX) + ("study_early_warning",),
    },
    "soybean_silo": {
        'f"outlet_flow_{k}"': ("outlet_flow_no_tube", "outlet_flow_tube"),
        'f"discharge_time_{k}"': ("discharge_time_no_tube", "discharge_time_tube"),
        'f"discharge_time_beverloo_{k}"': ("discharge_time_beverloo_no_tube", "discharge_time_beverloo_tube"),
        'f"gamma_{k}"': ("gamma_no_tube", "gamma_tube"),
        'f"gamma_80mm_{k}"': ("gamma_80mm_no_tube", "gamma_80mm_tube"),
        'f"gamma_max_over_max_{k}"': ("gamma_max_over_max_no_tube", "gamma_max_over_max_tube"),
        'f"gamma_smoothing_{k}"': NO_PAPER,
        'f"flow_regime_{k}"': ("flow_regime_no_tube", "flow_regime_tube"),
        '"funnel_onset_height_no_tube"': ("funnel_onset_height_no_tube",),
        '"tube_contents_left"': ("tube_contents_left",),
        'f"max_static_band_{k}"': ("max_static_band_no_tube", "max_static_band_tube"),
        'f"static_max_height_{k}"': ("static_max_height_no_tube", "static_max_height_tube"),
        'f"static_at_rest_{k}"': NO_PAPER,
        'f"janssen_ratio_{k}"': NO_PAPER,
        'f"janssen_position_{k}"': NO_PAPER,
        'f"wall_friction_mobilised_{k}"': NO_PAPER,
        'f"heap_angle_{k}"': ("heap_angle_no_tube", "heap_angle_tube"),
        'f"max_static_pressure_{k}"': NO_PAPER,
        '"tube_passable"': NO_PAPER,
        '"discharge_time_ratio"': ("discharge_time_ratio",),
        "f\"halfstep_{_key(pr['tube'])}\"": NO_PAPER,
        "tube_study_key(r)": _tube_study(),
    },
    "silo_bottoms_2d": {
        'f"{key}_{which}"': tuple(f"{k}_{w}" for k in ("pressure_static", "pressure_discharge", "max_segment_pressure")
                                  for w in ("highest", "lowest")),
        # the rows of a folder without all three bottoms
        "h": ("flow_rate_highest", "pressure_discharge_highest", "pressure_discharge_lowest", "dead_zone_flat"),
        '"flow_rate_highest"': ("flow_rate_highest",),
        '"outlet_segment_pressure"': ("outlet_segment_pressure",),
        '"arch_alternation"': ("arch_alternation",),
        '"dead_zone_flat"': ("dead_zone_flat",),
        '"timestep"': NO_PAPER,
        'f"{claim}"': _EQUAL_MASS,
        '"flow_time_scale"': ("flow_time_scale",),
        '"arch_rate"': ("arch_rate",),
        '"arch_study_alternation"': ("arch_study_alternation",),
        '"damping_time_scale"': ("damping_time_scale",),
        '"damping_flat_fastest"': ("damping_flat_fastest",),
        'f"study_{claim}"': tuple("study_" + c for c in _EQUAL_MASS),
        '"double_reading"': ("double_reading",),
    },
    "vibrating_silo": {
        '"janssen_static"': ("janssen_static",),
        '"janssen_length_over_width"': NO_PAPER,
        '"hydrostatic_fill"': ("hydrostatic_fill",),
        # quick: the 50 Hz / 3 mm row; reference: 20 Hz / 1.5 mm at 5 orifices; box_size study: 50 Hz / 2 mm
        'f"bottom_before_open_{_case_key(c)}"': ("bottom_before_open_50Hz_3mm_D55", "bottom_before_open_50Hz_2mm_D55")
                                                 + tuple(f"bottom_before_open_20Hz_1.5mm_D{d}" for d in _VIB_D_REF),
        # "" = static walls (quick and reference), "_20Hz" = 20 Hz / 1.5 mm walls (reference)
        'f"beverloo_C{suffix}"': ("beverloo_C", "beverloo_C_20Hz"),
        'f"beverloo_k{suffix}"': ("beverloo_k", "beverloo_k_20Hz"),
        'f"beverloo_C_fixed_k{suffix}"': ("beverloo_C_fixed_k", "beverloo_C_fixed_k_20Hz"),
        'f"regime_{_case_key(c)}"': tuple(f"regime_static_D{d}" for d in ("45", "55", "65") + _VIB_D_REF[:-1])
                                    + tuple(f"regime_20Hz_1.5mm_D{d}" for d in _VIB_D_REF)
                                    + ("regime_50Hz_3mm_D55", "regime_50Hz_2mm_D55", "regime_static_frictionless_D55"),
        # SHEAR_VALUES
        "name": ("wall_shear_rate_20Hz", "wall_shear_rate_50Hz"),
        "f\"{name}_measured_over_estimate_{k.split('_per_s')[0][16:] or 'all'}\"": NO_PAPER,
        # WALL_CLAIMS with a claim (the static walls' row has none)
        'f"walls_after_opening_{_case_key(c)}"': ("walls_after_opening_50Hz_3mm_D55",)
                                                 + tuple(f"walls_after_opening_20Hz_1.5mm_D{d}" for d in _VIB_D_REF),
        '"box_size_flow_rate_ratio"': ("box_size_flow_rate_ratio",),
        '"box_size_scaled_rate_ratio"': ("box_size_scaled_rate_ratio",),
    },
    "pea_cohesion_test": {
        'f"bulk_cohesion_g{g:g}{tag}"': NO_PAPER,
        'f"calibrated_gamma_c{cr:g}"': NO_PAPER,
        '"rumpf_cohesion_at_cmax"': ("rumpf_cohesion_at_cmax",),
    },
}


def headline_expressions(source: str) -> set:
    """Every expression passed as ``headline=`` in ``source``, as written (whitespace
    squeezed): from ``=`` to the first ``,`` or closing bracket outside brackets and strings."""
    out = set()
    for m in re.finditer(r"(?<![A-Za-z0-9_])headline=", source):
        i, depth, quote, expr = m.end(), 0, None, []
        while i < len(source):
            ch = source[i]
            if quote:
                if ch == "\\":
                    expr.append(source[i:i + 2])
                    i += 2
                    continue
                if ch == quote:
                    quote = None
            elif ch in "\"'":
                quote = ch
            elif ch in "([{":
                depth += 1
            elif ch in ")]}":
                if depth == 0:
                    break
                depth -= 1
            elif ch == "," and depth == 0:
                break
            expr.append(ch)
            i += 1
        out.add(re.sub(r"\s+", " ", "".join(expr)).strip())
    return out


def fstring_pattern(expr: str):
    """A regex matching every value of a single f-string literal (None for other expressions)."""
    m = re.fullmatch(r'f"([^"]*)"', expr) or re.fullmatch(r"f'([^']*)'", expr)
    if not m:
        return None
    parts, body, i = [], m.group(1), 0
    while i < len(body):
        if body[i] == "{":
            depth, j = 1, i + 1
            while depth:
                depth += {"{": 1, "}": -1}.get(body[j], 0)
                j += 1
            parts.append(r"[A-Za-z0-9_.-]*")
            i = j
        else:
            parts.append(re.escape(body[i]))
            i += 1
    return re.compile("".join(parts))


def members(scenario: str) -> set:
    return {h for hs in HEADLINES[scenario].values() for h in hs}


def _source(scenario):
    with open(os.path.join(REPO, "analysis", f"{scenario}.py")) as f:
        return f.read()


@pytest.mark.parametrize("scenario", sorted(HEADLINES))
def test_every_headline_expression_of_the_analysis_is_listed(scenario):
    found = headline_expressions(_source(scenario))
    listed = set(HEADLINES[scenario])
    assert not found - listed, (f"analysis/{scenario}.py has headline= expressions this test does not list (add "
                                f"their values, () if no paper value): {sorted(found - listed)}")
    assert not listed - found, f"listed but no longer in analysis/{scenario}.py: {sorted(listed - found)}"


@pytest.mark.parametrize("scenario", sorted(HEADLINES))
def test_listed_values_belong_to_their_expression(scenario):
    for expr, values in HEADLINES[scenario].items():
        for h in values:
            assert MARKER_CHARS.fullmatch(h), f"{scenario}: headline {h!r} has characters a marker id cannot hold"
        if re.fullmatch(r'"[^"{}]*"', expr) and values:
            assert values == (expr.strip('"'),), f"{scenario}: the literal {expr} lists {values}"
        pat = fstring_pattern(expr)
        if pat is not None:
            bad = [h for h in values if not pat.fullmatch(h)]
            assert not bad, f"{scenario}: {bad} are not values of {expr}"


def _stored_rows(scenario):
    """Report rows of the stored summaries holding headline keys: the smoke baseline and the
    stored studies (rebuilt by each study's report_rows)."""
    rows = []
    path = os.path.join(BASELINE, f"{scenario}.summary.json")
    if os.path.exists(path):
        with open(path) as f:
            rows += [dict(r, _from=os.path.relpath(path, REPO)) for r in json.load(f)["report"]]
    mod = api.analysis_module(scenario)
    for name, study in getattr(mod, "STUDIES", {}).items():
        if study.report_rows is None or not os.path.exists(pipeline.stored_study_path(scenario, name)):
            continue
        data = pipeline.load_study(os.path.join(REPO, "no_such_results_folder"), scenario, name, study)
        rows += [dict(r, _from=f"docs/studies/{scenario}_{name}.json") for r in study.report_rows(data)]
    return [r for r in rows if r.get("headline") and r.get("verdict") != "no paper value"]


@pytest.mark.parametrize("scenario", sorted(HEADLINES))
def test_stored_rows_with_a_paper_value_are_listed(scenario):
    listed = members(scenario)
    missing = sorted({(r["headline"], r["_from"]) for r in _stored_rows(scenario) if r["headline"] not in listed})
    assert not missing, f"{scenario}: stored rows with a paper value missing from the list: {missing}"


@pytest.mark.parametrize("scenario", sorted(HEADLINES))
def test_every_headline_compared_with_a_paper_has_a_why_marker(scenario):
    doc = os.path.join(REPO, "docs", f"{scenario}.md")
    assert os.path.exists(doc), f"docs/{scenario}.md is missing: the report cannot link its rows"
    anchors = report.doc_anchors(scenario)
    missing = sorted(members(scenario) - anchors)
    assert not missing, (f"docs/{scenario}.md has no <a id=\"why-HEADLINE\"></a> for {len(missing)} headline(s) "
                         f"compared with a paper: {missing}")


@pytest.mark.parametrize("scenario", sorted(HEADLINES))
def test_markers_are_unique_and_on_their_own_lines(scenario):
    with open(os.path.join(REPO, "docs", f"{scenario}.md")) as f:
        lines = f.read().split("\n")
    ids = [m for line in lines for m in MARKER.findall(line)]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    assert not dup, f"docs/{scenario}.md: markers given more than once: {dup}"
    for n, line in enumerate(lines, 1):
        if MARKER.search(line):
            rest = MARKER.sub("", line).strip()
            assert rest in ("", "*", "-"), f"docs/{scenario}.md:{n}: a marker shares its line with text: {line!r}"
            assert n < len(lines) and lines[n].strip(), \
                f"docs/{scenario}.md:{n}: a marker must stand right before its paragraph's text"


def test_doc_link_points_at_the_why_marker(tmp_path):
    assert "dry_emptying_time" in report.doc_anchors("pea_silo")
    link = report._doc_link(str(tmp_path), "pea_silo", {"headline": "dry_emptying_time"})
    assert link.endswith("#why-dry_emptying_time)"), link
    assert "[why: docs/pea_silo.md#why-dry_emptying_time]" in link
    fallback = report._doc_link(str(tmp_path), "pea_silo", {"headline": "no_such_headline"})
    assert "#why-" not in fallback and fallback.endswith("pea_silo.md)"), fallback
