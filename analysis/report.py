"""REPORT.md and REPORT.html from stored results only (summary.json files, the
speed-against-error and study summaries, the stored reference-level summaries).

At the top, one grid: scenario x headline, each cell the verdict (reproduced / not
reproduced / no paper value / not resolved at this level) with this folder's number
and the reference level's.  Below it, each scenario's section: costs, the
paper-vs-ours table (with the reference level's numbers beside ours when stored), its
figures, its speed-against-error sweep and findings, its studies.  Then the studies
not tied to a scenario.  Inputs that are incomplete or belong to another scenario or
level are refused with a message naming the file.  Nothing here names a scenario.
"""
from __future__ import annotations

import base64
import html
import os
import re

from analysis import io, paper, pipeline, speed_error
from silolib.params.base import LEVELS
from silolib.tables import level_table

VERDICT_CLASS = {paper.REPRODUCED: "ok", paper.NOT_REPRODUCED: "bad", paper.NO_PAPER_VALUE: "none",
                 paper.NOT_RESOLVED: "unres"}


def _fmt(v):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _pct(e):
    return "—" if e is None else f"{100 * e:+.1f} %"


def _abs_pct(e):
    return "—" if e is None else f"{100 * e:.1f} %"


def load_summary(out_root: str, scenario: str) -> dict | None:
    """The scenario's summary.json, checked; None when it does not exist."""
    return pipeline.load_summary(out_root, scenario)


# ---- blocks: one document, written as Markdown and as HTML -----------------------------------
# ("h", level, text) | ("p", text) | ("table", header, rows, classes) | ("img", path) |
# ("raw_md", text) where text may hold **bold** and [label](link)

def _inline_md(text: str) -> str:
    return text


def _inline_html(text: str) -> str:
    out = html.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r"<a href='\2'>\1</a>", out)
    return out


def to_markdown(blocks) -> str:
    lines = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            lines += ["#" * b[1] + " " + b[2], ""]
        elif kind == "p":
            lines += [_inline_md(b[1]), ""]
        elif kind == "table":
            _, header, rows, _ = b
            lines.append("| " + " | ".join(header) + " |")
            lines.append("|" + "---|" * len(header))
            for r in rows:
                lines.append("| " + " | ".join(str(c).replace("|", "/").replace("\n", " ") for c in r) + " |")
            lines.append("")
        elif kind == "img":
            lines += [f"![{os.path.basename(b[1])}]({b[1]})", ""]
        elif kind == "grid":
            lines += ["| scenario | verdicts |", "|---|---|"]
            for name, cells in b[1]:
                lines.append(f"| {name} | " + "<br>".join(c.replace("\n", " — ") for c, _ in cells) + " |")
            lines.append("")
    return "\n".join(lines) + "\n"


def markdown_blocks(text: str, demote: int = 0) -> list:
    """Blocks of a plain Markdown text (headings, pipe tables, paragraphs and list items),
    headings moved down by ``demote`` levels."""
    blocks, table = [], None
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if table is None:
                table = [cells, []]
            elif not all(set(c) <= set("-: ") for c in cells):
                table[1].append(cells)
            continue
        if table is not None:
            blocks.append(("table", table[0], table[1], None))
            table = None
        m = re.match(r"^(#+)\s+(.*)", line)
        if m:
            blocks.append(("h", len(m.group(1)) + demote, m.group(2).strip()))
        elif line.strip():
            blocks.append(("p", line.strip()))
    return blocks


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def to_html(blocks, out_root: str) -> str:
    out = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>Reproduction report</title>",
           "<style>body{font-family:sans-serif;max-width:1200px;margin:auto;padding:0 1em}"
           "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #999;padding:3px 6px;"
           "vertical-align:top;font-size:0.9em}img{max-width:100%}code{background:#eee}"
           "td.ok{background:#c8efc8}td.bad{background:#f6c6c6}td.none{background:#eee}"
           "td.unres{background:#f9e4b7}.cells{display:flex;flex-wrap:wrap;gap:4px}"
           ".cell{width:13em;padding:3px;border:1px solid #aaa;font-size:0.8em;overflow-wrap:anywhere}.cell.ok{background:#c8efc8}"
           ".cell.bad{background:#f6c6c6}.cell.none{background:#eee}.cell.unres{background:#f9e4b7}"
           "</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            k = min(b[1], 6)
            out.append(f"<h{k} id='{_slug(b[2])}'>{_inline_html(b[2])}</h{k}>")
        elif kind == "p":
            out.append(f"<p>{_inline_html(b[1])}</p>")
        elif kind == "table":
            _, header, rows, classes = b
            out.append("<table><tr>" + "".join(f"<th>{_inline_html(h)}</th>" for h in header) + "</tr>")
            for i, r in enumerate(rows):
                rc = classes[i] if classes else [""] * len(r)
                out.append("<tr>" + "".join(
                    f"<td class='{c}'>" + _inline_html(str(v)).replace("\n", "<br>") + "</td>"
                    for v, c in zip(r, rc)) + "</tr>")
            out.append("</table>")
        elif kind == "grid":
            out.append("<table class='grid'><tr><th>scenario</th><th>verdict of each headline "
                       "(green reproduced, red not, grey no paper value, amber not resolved at this level)</th></tr>")
            for name, cells in b[1]:
                out.append(f"<tr><td><a href='#{_slug(name)}'>{html.escape(name)}</a></td><td><div class='cells'>"
                           + "".join(f"<div class='cell {c}'>" + _inline_html(t).replace("\n", "<br>") + "</div>"
                                     for t, c in cells) + "</div></td></tr>")
            out.append("</table>")
        elif kind == "img":
            with open(os.path.join(out_root, b[1]), "rb") as f:
                data = base64.b64encode(f.read()).decode()
            out.append(f"<p><img alt='{html.escape(os.path.basename(b[1]))}' "
                       f"src='data:image/png;base64,{data}'></p>")
    out.append("</body></html>")
    return "\n".join(out)


# ---- pieces ------------------------------------------------------------------------------------

def doc_anchors(scenario: str) -> set:
    """The ``<a id="why-HEADLINE"></a>`` markers of ``docs/<scenario>.md``: the paragraph
    that says why a headline is not reproduced (or not resolved) starts with one."""
    doc = os.path.join(io.repo_root(), "docs", f"{scenario}.md")
    if not os.path.exists(doc):
        return set()
    with open(doc) as f:
        return set(re.findall(r'<a id="why-([A-Za-z0-9_.-]+)"></a>', f.read()))


def _doc_link(out_root: str, scenario: str, row: dict, anchors=None) -> str:
    """A link to the paragraph of the scenario's docs that says why (its ``why-<headline>``
    marker), else to the docs file."""
    doc = os.path.join(io.repo_root(), "docs", f"{scenario}.md")
    if not os.path.exists(doc):
        return ""
    rel = os.path.relpath(doc, out_root)
    anchors = doc_anchors(scenario) if anchors is None else anchors
    h = row.get("headline") or ""
    if h in anchors:
        return f"[why: docs/{scenario}.md#why-{h}]({rel}#why-{h})"
    return f"[why: docs/{scenario}.md]({rel})"


def _reference_by_headline(ref) -> dict:
    if not ref:
        return {}
    return {r["headline"]: r for r in ref["report"] if r.get("headline")}


def _short(v, n: int = 90) -> str:
    """A number or text cut to ``n`` characters for a grid cell (the table has it whole)."""
    t = _fmt(v)
    return t if len(t) <= n else t[: n - 1] + "…"


def no_summary_text(scenario: str) -> str:
    """Why a scenario has no numbers here: no completed run, and the levels it has tables
    for (a scenario may have no table at the level this folder ran)."""
    have = [lvl for lvl in LEVELS if os.path.exists(level_table(scenario, lvl))]
    return f"no completed run here (its level tables: {', '.join(have) or 'none'})"


def grid_block(out_root: str, entries) -> list:
    """The verdict grid: one row per scenario, one cell per headline row of its table
    (verdict, this folder's number, the reference level's number where stored)."""
    rows = []
    for name, summary, ref in entries:
        if summary is None:
            rows.append((name, [(no_summary_text(name), "")]))
            continue
        refs = _reference_by_headline(ref)
        cells = []
        for r in [r for r in summary["report"] if r.get("headline")]:
            text = f"**{r['headline']}**: {r['verdict']}\n{summary['level']}: {_short(r.get('ours'))}"
            rr = refs.get(r["headline"])
            if rr is not None:
                text += f"\nreference: {_short(rr.get('ours'))} ({rr['verdict']})"
            cells.append((text, VERDICT_CLASS.get(r["verdict"], "")))
        rows.append((name, cells))
    if not any(cells for _, cells in rows):
        return [("p", "No scenario has a summary with headline rows yet.")]
    return [("grid", rows)]


def table_block(out_root: str, scenario: str, summary: dict, ref) -> list:
    refs = _reference_by_headline(ref)
    with_ref = bool(refs)
    header = ["quantity", "paper", f"ours ({summary['level']})"] + (["reference level"] if with_ref else []) + \
             ["difference", "tolerance", "verdict", "note"]
    rows, classes = [], []
    for r in summary["report"]:
        note = r.get("note") or ""
        if r["verdict"] == paper.NOT_RESOLVED:
            note = (note + "; " if note else "") + f"not resolved: {r.get('not_resolved_why', '')}"
        if r["verdict"] in (paper.NOT_REPRODUCED, paper.NOT_RESOLVED):
            link = _doc_link(out_root, scenario, r)
            note = (note + " " + link).strip()
        cells = [r["quantity"], _fmt(r.get("paper")), _fmt(r.get("ours"))]
        if with_ref:
            rr = refs.get(r.get("headline"))
            cells.append("—" if rr is None else f"{_fmt(rr.get('ours'))} ({rr['verdict']})")
        cells += [_fmt(r.get("difference")), _fmt(r.get("tolerance")), r["verdict"], note]
        rows.append(cells)
        cls = [""] * len(cells)
        cls[-2] = VERDICT_CLASS.get(r["verdict"], "")
        classes.append(cls)
    blocks = [("table", header, rows, classes)]
    if ref is not None:
        blocks.append(("p", f"Reference level: from {ref['source']}."))
    return blocks


def sweep_blocks(out_root: str, scenario: str) -> tuple[list, list, float]:
    """Blocks of the measured speed-against-error sweep of ``scenario``, the figures it
    shows and the sweep's CPU s; says so when there is no sweep data."""
    table = os.path.join("yade_scripts", "tables", f"{scenario}.sweep.table")
    head = [("h", 3, f"Speed against error: sweep `{table}`")]
    se = speed_error.load(out_root, scenario)
    if se is None:
        stored = io.run_files(io.sweep_dir(out_root), scenario)
        if stored:
            return head + [("p", f"{len(stored)} sweep run file(s) are stored under `sweep/{scenario}/runs/` but "
                            "there is no speed-against-error summary: its analysis refused them (see the message "
                            "of `./run_all.sh`; e.g. the reference row has not been run yet).")], [], 0.0
        if os.path.exists(os.path.join(io.repo_root(), table)):
            return head + [("p", f"No sweep data stored: no row of `{table}` has a complete run under "
                            f"`sweep/{scenario}/runs/` (run `./run_all.sh --sweep --only {scenario}`).")], [], 0.0
        return head + [("p", "No sweep table for this scenario.")], [], 0.0
    blocks, figs = list(head), []
    if se.get("source"):
        blocks.append(("p", f"From the stored measured sweep summary {se['source']}; run `./run_all.sh --sweep "
                            f"--only {scenario}` to remeasure it on this machine."))
    for fpath in se.get("figures", []):
        if not os.path.exists(os.path.join(out_root, fpath)):
            raise ValueError(f"{scenario}/speed_error.json: figure {fpath} is listed but missing")
        blocks.append(("img", fpath))
        figs.append(fpath)
    keys = [h[0] for h in se["headlines"]]
    skip = se.get("not_in_max") or {}
    blocks.append(("p", "Relative error of each headline against the reference row "
                        f"`{se['reference']}` ((x − x_ref)/|x_ref|, one run per row, so it includes the "
                        "realisation noise of a DEM run); CPU s of the run file; front = on the Pareto front "
                        "of (CPU s, max |error|)."))
    header = ["row", "role", "level", "CPU s", "× faster than ref."] + \
             [f"{h[1]} [{h[2]}]" + (" (not in max)" if h[0] in skip else "") for h in se["headlines"]] + \
             ["max abs error", "front"]
    rows = []
    for r in se["rows"]:
        role = "+".join(r["roles"])
        if not r["run"]:
            rows.append([r["description"], role, r["level"], "not run", "—"] + ["—"] * len(keys) + ["—", "—"])
            continue
        cells = []
        for k in keys:
            v = (r.get("headlines") or {}).get(k)
            cells.append("—" if v is None else (f"{v:.4g} (ref.)" if "reference" in r["roles"]
                                                else f"{v:.4g} ({_pct(r['errors'].get(k))})"))
        sp = r.get("speedup_vs_reference")
        rows.append([r["description"], role, r["level"], f"{r['cpu_time_s']:.1f}",
                     "—" if sp is None else f"{sp:.2g}"] + cells +
                    [_abs_pct(r["max_abs_error"]), "yes" if r["on_front"] else ""])
    blocks.append(("table", header, rows, None))
    labels = {h[0]: h[1] for h in se["headlines"]}
    for k, why in skip.items():
        blocks.append(("p", f"Not in the max abs error: {labels.get(k, k)} ({why})."))
    q, f = se.get("quick"), se.get("full")
    cpu = sum(r["cpu_time_s"] for r in se["rows"] if r["run"])
    blocks.append(("p", f"Pareto front (by cost): {', '.join(se['front']) or '—'}. Quick level: "
                        f"{q or 'not a row of the sweep'}; full level: {f or 'not a row of the sweep (not run)'}. "
                        f"{se.get('n_rows_run', '?')} of {len(se['rows'])} rows run, {cpu:.0f} CPU s in all "
                        f"(machine: {se.get('nproc', '?')} cores)."))
    findings = speed_error.check_findings(se, io.speed_error_path(out_root, scenario))
    if findings:
        blocks.append(("h", 4, "Findings of the speed-against-error studies"))
        for item in findings:
            blocks.append(("p", f"**{item['title']}.** {item['text']} (source: {item['source']})"))
    return blocks, figs, cpu


def study_blocks(out_root: str, scenario: str) -> list:
    from analysis import scenario as api
    mod = api.analysis_module(scenario)
    blocks = []
    for name, study in getattr(mod, "STUDIES", {}).items():
        data = pipeline.load_study(out_root, scenario, name, study)
        blocks.append(("h", 3, f"Study: {study.title}"))
        if data is None:
            blocks.append(("p", f"Not run here and no stored copy (`./run_all.sh --study {name} --only {scenario}`)."))
            continue
        blocks.append(("p", f"From {data['source']}."))
        if study.section is not None:
            blocks += markdown_blocks("\n".join(study.section(data)), demote=3)
        for fpath in data.get("figures", []) if data.get("source") == "this results folder" else []:
            if os.path.exists(os.path.join(out_root, fpath)) and fpath.endswith(".png"):
                blocks.append(("img", fpath))
    return blocks


def build_report(out_root: str, names) -> list[str]:
    """Write ``REPORT.md`` and ``REPORT.html`` under ``out_root``; returns their paths."""
    names = list(names)
    sections, entries = [], []
    n_rep = n_rows = n_unres = n_fronts = 0
    total_cpu = sweep_cpu = 0.0
    levels_used = set()
    for s in names:
        runs = io.completed_runs(out_root, s)
        c = pipeline.costs(runs)
        summary = load_summary(out_root, s)
        if summary is not None and runs and summary["level"] != pipeline._level_text(c["levels"]):
            raise ValueError(f"{io.summary_path(out_root, s)}: level {summary['level']!r} but the stored runs "
                             f"are at {c['levels']} (stale summary: rerun the analysis)")
        if summary is not None and not runs:
            raise ValueError(f"{io.summary_path(out_root, s)}: a summary without any completed run file "
                             "(stale summary: rerun the analysis)")
        ref = pipeline.load_reference(out_root, s)
        if ref is not None and summary is not None and ref.get("source") == "this results folder":
            ref = None      # this folder is the reference level: its numbers are the 'ours' column
        entries.append((s, summary, ref))
        total_cpu += c["cpu_time_s"]
        levels_used.update(c["levels"])
        blocks = [("h", 2, s)]
        pss = c["particle_steps_per_s"]
        blocks.append(("p", f"Level: {', '.join(c['levels']) or '—'}; {c['n_runs']} runs; "
                            f"{c['cpu_time_s']:.1f} CPU s; "
                            f"{'—' if pss is None else f'{pss:.3g}'} particle-steps/s "
                            f"(machine: {os.cpu_count()} cores)."))
        if summary is None:
            blocks.append(("p", f"No summary.json: {no_summary_text(s)}."))
        else:
            if summary["report"]:
                blocks += table_block(out_root, s, summary, ref)
            for r in summary["report"]:
                if r["verdict"] in (paper.REPRODUCED, paper.NOT_REPRODUCED):
                    n_rows += 1
                    n_rep += r["verdict"] == paper.REPRODUCED
                n_unres += r["verdict"] == paper.NOT_RESOLVED
            for fpath in summary.get("figures", []):
                if not os.path.exists(os.path.join(out_root, fpath)):
                    raise ValueError(f"{s}/summary.json: figure {fpath} is listed but missing")
                blocks.append(("img", fpath))
        sb, sfigs, scpu = sweep_blocks(out_root, s)
        blocks += sb
        n_fronts += bool(sfigs)
        sweep_cpu += scpu
        blocks += study_blocks(out_root, s)
        if os.path.exists(os.path.join(io.repo_root(), "docs", f"{s}.md")):
            blocks.append(("p", f"Choices and details: `docs/{s}.md`."))
        sections.append(blocks)
    for title, lines, figs in pipeline.global_study_sections(out_root):
        blocks = [("h", 2, title)] + [("img", f) for f in figs]
        blocks += markdown_blocks("\n".join(lines), demote=2)
        sections.append(blocks)
    head = [("h", 1, "Reproduction report"),
            ("p", f"Headline numbers reproduced: **{n_rep} of {n_rows}** that have a paper value and are "
                  f"resolved at this level ({n_unres} more not resolved at this level); levels: "
                  f"{', '.join(sorted(levels_used)) or '—'}; total CPU time of the stored runs {total_cpu:.0f} s."),
            ("p", f"Speed-against-error fronts: {n_fronts} of {len(names)} scenarios, from sweep runs "
                  f"(this results folder's, or the measured summaries kept in docs/speed_error/, as each "
                  f"section says; {sweep_cpu:.0f} CPU s of sweep runs, not in the total above)."),
            ("p", "Every number below is read from the stored run files and summary files "
                  "(`./run_all.sh --redraw` rebuilds this page without simulating)."),
            ("h", 2, "Verdicts at a glance")] + grid_block(out_root, entries)
    blocks = head + [b for sec in sections for b in sec]
    md_path = os.path.join(out_root, "REPORT.md")
    _write_text(md_path, to_markdown(blocks))
    html_path = os.path.join(out_root, "REPORT.html")
    _write_text(html_path, to_html(blocks, out_root))
    return [md_path, html_path]


def _write_text(path, text):
    with io.atomic_write(path) as tmp, open(tmp, "w") as f:
        f.write(text)


def readme_tables(out_root: str, names) -> str:
    """Markdown for the README's "current results": one table per scenario with the
    headline rows that have a paper value (quantity, paper, ours, the reference level's
    number where stored, verdict), from the same summaries as the report."""
    out = []
    for s in names:
        summary = load_summary(out_root, s)
        ref = pipeline.load_reference(out_root, s)
        if summary is None:
            out += [f"### `{s}`", "", f"No results: {no_summary_text(s)}.", ""]
            if ref is not None:     # a scenario measured only at the reference level (a calibration)
                out += [f"Stored reference level: {ref['source']}.", "",
                        "| quantity | reference | verdict |", "|---|---|---|"]
                out += ["| " + " | ".join(str(x).replace("|", "/").replace("\n", " ")
                                          for x in (r["quantity"], _fmt(r.get("ours")), r["verdict"])) + " |"
                        for r in ref["report"]]
                out.append("")
            continue
        refs = _reference_by_headline(ref) if ref and ref.get("source") != "this results folder" else {}
        c = pipeline.costs(io.completed_runs(out_root, s))
        out += [f"### `{s}` — details in `docs/{s}.md`", "",
                f"Level {summary['level']}: {c['n_runs']} runs, {c['cpu_time_s']:.0f} CPU s"
                + (f"; reference level: {ref['source']}" if refs else "") + ".", ""]
        header = "| quantity | paper | ours | " + ("reference | " if refs else "") + "verdict |"
        out += [header, "|" + "---|" * (header.count("|") - 1)]
        for r in summary["report"]:
            if r["verdict"] == paper.NO_PAPER_VALUE:
                continue
            value = _fmt(r.get("paper"))
            src = r.get("source") or ""
            if src and value.endswith(f" ({src})"):
                value = value[: -len(src) - 3] + f" ({src.split(':')[0].split(' (')[0]})"
            cells = [r["quantity"], value, _fmt(r.get("ours"))]
            if refs:
                rr = refs.get(r.get("headline"))
                cells.append("—" if rr is None else f"{_fmt(rr.get('ours'))} ({rr['verdict']})")
            cells.append(r["verdict"] + (f" ({r['not_resolved_why']})" if r["verdict"] == paper.NOT_RESOLVED else ""))
            out.append("| " + " | ".join(str(x).replace("|", "/").replace("\n", " ") for x in cells) + " |")
        out.append("")
    return "\n".join(out)
