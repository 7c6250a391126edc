"""The report page: one self-contained ``report.html`` (inline CSS, relative PNG links).

It gathers the comparison table, the winner and its rule, the per-user tables, the figures and
the falling-object height limits, and says plainly what is missing (crashed runs, side
experiments that were not in the sweep) and when the data are synthetic.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gripnet.report.collect import MissingRun, Run, write_text_atomic
from gripnet.report.tables import (
    PRINT_COLUMNS,
    ComparisonRow,
    HeightRow,
    Table,
    num,
    pct,
    timing_row_kinds,
)

REPORT_HTML = "report.html"

SYNTHETIC_BANNER = (
    "SYNTHETIC DATA — not comparable with the paper's percentages. These runs were trained and "
    "tested on generated glove data; their numbers check the software, not the method."
)

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:1.5em auto;
max-width:1200px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.8em}
h3{font-size:1em;margin-bottom:.3em}
table{border-collapse:collapse;margin:.4em 0 1em;font-size:.85em}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:right;white-space:nowrap}
th{background:#f3f3f3}td.l,th.l{text-align:left}
.banner{background:#b00020;color:#fff;font-weight:bold;padding:.7em 1em;font-size:1.1em}
.warn{background:#fff4e5;border-left:4px solid #e69500;padding:.4em .8em}
.ok{background:#e8f5e9;border-left:4px solid #2e7d32;padding:.4em .8em}
.bad{background:#fdecea;border-left:4px solid #b00020;padding:.4em .8em}
.note{color:#555;font-size:.85em}img{max-width:100%;border:1px solid #ddd}
code{background:#f5f5f5;padding:0 .2em}pre{background:#f5f5f5;padding:.5em;overflow-x:auto;font-size:.8em}
"""


@dataclass
class Page:
    """Everything the page shows, already computed (the renderer only formats)."""

    sweep_dir: str
    generated: str
    version: str
    synthetic: bool
    runs: Sequence[Run]
    missing: Sequence[MissingRun]
    warnings: Sequence[str]
    rows: Sequence[ComparisonRow]
    csv_name: str
    winner: dict[str, Any]
    winner_file: str
    accuracy_png: str | None
    known_unseen: Table | None
    user_tables: Sequence[tuple[str, Table, Table]]
    timing_tables: Sequence[tuple[str, Table, Table | None]]
    traces_png: str | None
    traces_caption: str
    traces_notes: Sequence[str]
    curves: dict[str, tuple[str | None, str]] = field(default_factory=dict)
    heights: Sequence[HeightRow] = ()
    height_regions: str = ""
    height_problems: Sequence[str] = ()


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _table(header: Sequence[str], body: Sequence[Sequence[str]], left: int = 1) -> str:
    """An HTML table whose first ``left`` columns are text (left-aligned)."""
    th = "".join(
        f'<th class="{"l" if i < left else ""}">{_e(h)}</th>' for i, h in enumerate(header)
    )
    trs = [
        "<tr>"
        + "".join(f'<td class="{"l" if i < left else ""}">{_e(c)}</td>' for i, c in enumerate(row))
        + "</tr>"
        for row in body
    ]
    return f"<table><thead><tr>{th}</tr></thead><tbody>{''.join(trs)}</tbody></table>"


def _small_table(t: Table, kinds: Sequence[str] | str = "fraction") -> str:
    per_row = [kinds] * len(t.rows) if isinstance(kinds, str) else list(kinds)
    body = [
        [label, *(t.cell_text(v, k) for v in cells)]
        for (label, cells), k in zip(t.rows, per_row, strict=True)
    ]
    note = f'<div class="note">{_e(t.note)}</div>' if t.note else ""
    return f"<h3>{_e(t.title)}</h3>" + _table(["", *t.columns], body) + note


_EXTRA_COLUMNS = (
    ("unsafe early (recordings)", lambda r: pct(r.unsafe_early_rate)),
    ("never released", lambda r: pct(r.never_rate)),
    ("|rel-cmd| s", lambda r: num(r.timing_abs_err_s)),
    ("capped thr.", lambda r: num(r.threshold_capped, digits=3)),
    ("train s total", lambda r: num(r.train_time_s, digits=1)),
)


def _comparison(rows: Sequence[ComparisonRow]) -> str:
    cols = (*PRINT_COLUMNS, *_EXTRA_COLUMNS)
    return _table([h for h, _ in cols], [[f(r) for _, f in cols] for r in rows], left=2)


def _winner(w: dict[str, Any], winner_file: str) -> str:
    out = [f"<p><b>Rule</b> (<code>--rule {_e(w['rule_name'])}</code>): {_e(w['rule'])}.</p>"]
    win = w.get("winner")
    ev = (win or {}).get("events") or {}
    if win and w.get("rule_name") == "events" and ev.get("n"):
        worst = ev.get("worst_fold_early_rate")
        out.append(
            '<div class="ok"><b>Winner: '
            f"{_e(win['label'])}</b> on unseen {_e(w['split'])}: {ev['early']} of {ev['n']} "
            f"replayed handovers released early ({pct(ev['early_rate'], digits=2)} %, upper 95 % "
            f"bound {pct(ev['early_upper95'], digits=2)} %, worst fold "
            f"{pct(worst if worst is not None else math.nan)} %; cap {pct(w['cap'], digits=2)} %), "
            f"success {pct(ev['success_rate'])} %, late {pct(ev['late_rate'])} %, no release "
            f"{pct(ev['no_release_rate'])} %. Certifying the cap at 95 % confidence takes "
            f"{ev.get('trials_to_certify') or 'n/a'} handovers with none early. Run to export: "
            f"<code>{_e(win['run_dir'])}</code> (split hash "
            f"<code>{_e(str(win['split_hash'])[:12])}</code>).</div>"
        )
        if win.get("warning"):
            out.append(f'<p class="warn">{_e(win["warning"])}</p>')
        if win.get("export_note"):
            out.append(f'<p class="warn">{_e(win["export_note"])}</p>')
    elif win:
        out.append(
            '<div class="ok"><b>Winner: '
            f"{_e(win['label'])}</b> on unseen {_e(w['split'])}: accuracy "
            f"{pct(win['accuracy'] if win['accuracy'] is not None else math.nan, win.get('accuracy_std'))} %, "
            f"early release {pct(win['early_release_rate'] if win['early_release_rate'] is not None else math.nan, digits=2)} % "
            f"(cap {pct(w['cap'], digits=2)} %). Run to export: <code>{_e(win['run_dir'])}</code>"
            f" (split hash <code>{_e(str(win['split_hash'])[:12])}</code>).</div>"
        )
        if win.get("export_note"):
            out.append(f'<p class="warn">{_e(win["export_note"])}</p>')
    else:
        out.append(f'<div class="bad"><b>No winner.</b> {_e(w.get("reason"))}</div>')
    if w.get("candidates"):
        body = [
            [
                c["label"],
                pct(c["accuracy"] if c["accuracy"] is not None else math.nan),
                pct(
                    c["early_release_rate"] if c["early_release_rate"] is not None else math.nan,
                    digits=2,
                ),
                "yes" if c["qualifies"] else "no",
                c["why"],
            ]
            for c in w["candidates"]
        ]
        heads = (
            ["candidate", "handover success %", "handovers early %"]
            if w.get("rule_name") == "events"
            else ["candidate", "accuracy %", "early release %"]
        )
        out.append(_table([*heads, "qualifies", "why"], body))
    out.append(f'<p class="note">Written to <a href="{_e(winner_file)}">{_e(winner_file)}</a>.</p>')
    return "\n".join(out)


def _figure(png: str | None, alt: str, missing: str) -> str:
    if png:
        return f'<p><img src="{_e(png)}" alt="{_e(alt)}"></p>'
    return f'<p class="warn">{_e(missing)}</p>'


def _heights(p: Page) -> str:
    from gripnet.safety import RISK_VIEW_NOTE, SOURCE

    out = [
        "<p>The strict height limit <code>h_max = E / (m g)</code> for each object of the dataset, "
        f"with <code>E</code> the permissible energy of {_e(p.height_regions)} ({_e(SOURCE)}). "
        "No classifier accuracy or early-release rate justifies holding an object higher: an "
        "early release drops it from wherever it is.</p>"
    ]
    for prob in p.height_problems:
        out.append(f'<p class="warn">{_e(prob)}</p>')
    if p.heights:
        body = [
            [
                h.object,
                "unknown" if h.mass_kg is None else f"{h.mass_kg:g}",
                h.region,
                f"{h.energy_j:.4f}",
                h.height_text,
            ]
            for h in p.heights
        ]
        out.append(_table(["object", "mass (kg)", "region", "E (J)", "h_max (m)"], body, left=1))
        for w in sorted({h.warning for h in p.heights if h.warning}):
            out.append(f'<p class="bad"><b>WARNING:</b> {_e(w)}</p>')
        out.append(f'<p class="note">{_e(RISK_VIEW_NOTE)}.</p>')
    return "\n".join(out)


def _runs(p: Page) -> str:
    body = [
        [
            r.rel,
            r.label,
            r.split,
            str(len(r.folds)),
            r.split_hash[:12],
            r.dataset_hash[:12],
            str(len(r.metrics.get("skipped_groups") or [])),
            "yes" if r.synthetic else "no",
        ]
        for r in p.runs
    ]
    out = [
        _table(
            [
                "run folder",
                "model",
                "split",
                "folds",
                "split hash",
                "dataset hash",
                "skipped groups",
                "synthetic",
            ],
            body,
            left=3,
        )
    ]
    if p.missing:
        out.append(
            f'<div class="bad"><b>{len(p.missing)} run(s) without results</b> (not in any table):<ul>'
        )
        for m in p.missing:
            tail = f"<pre>{_e(chr(10).join(m.log_tail))}</pre>" if m.log_tail else ""
            out.append(f"<li><code>{_e(m.dir)}</code>: {_e(m.reason)}{tail}</li>")
        out.append("</ul></div>")
    return "\n".join(out)


def render(p: Page) -> str:
    """The page as one HTML string."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>gripnet report: {_e(p.sweep_dir)}</title><style>{_CSS}</style></head><body>",
    ]
    if p.synthetic:
        parts.append(f'<div class="banner">{_e(SYNTHETIC_BANNER)}</div>')
    parts += [
        "<h1>gripnet sweep report</h1>",
        f'<p class="note">Sweep <code>{_e(p.sweep_dir)}</code>: {len(p.runs)} run(s), '
        f"{len(p.missing)} without results; generated {_e(p.generated)} by gripnet {_e(p.version)}. "
        "Every run of one split kind read the same split (checked: one split hash per kind).</p>",
    ]
    for w in p.warnings:
        parts.append(f'<p class="warn">{_e(w)}</p>')
    if p.missing:
        parts.append(
            f'<p class="bad">{len(p.missing)} run folder(s) have no results; see '
            '<a href="#runs">Runs</a>.</p>'
        )
    parts += ["<h2>Winner</h2>", _winner(p.winner, p.winner_file)]
    parts += [
        "<h2>Comparison: model x split</h2>",
        _comparison(p.rows),
        '<p class="note">handovers = test recordings replayed whole through the release policy '
        "at the capped threshold, pooled over folds; ev early / success / late / norel = their "
        "per-handover outcomes (the safety gate); ub95 = one-sided upper 95 % Clopper-Pearson "
        "bound of the early rate; worst fold = the fold with the highest early rate. Frame "
        "columns: mean ± std over folds. early = hold frames classified release (the "
        "dangerous error); norel = release frames classified hold. capped = each fold's threshold "
        "chosen on calibration replays of its training side (never its test recordings) so that "
        "their pooled early-release rate stays within the cap; it is the deployed operating "
        "point, and the release timing (rel-cmd = predicted "
        "minus commanded release, over the test recordings that released; unsafe early = released "
        "before the receiver's grip was established) replays it through the release policy. "
        f'All columns: <a href="{_e(p.csv_name)}">{_e(p.csv_name)}</a>.</p>',
        _figure(p.accuracy_png, "accuracy by model and split", "no accuracy figure"),
    ]
    if p.known_unseen is not None:
        parts += ["<h2>Known vs unseen settings</h2>", _small_table(p.known_unseen)]
    parts.append("<h2>Per-user accuracy (Table 4 style)</h2>")
    for label, t05, tcap in p.user_tables:
        parts += [f"<h3>{_e(label)}</h3>", _small_table(t05), _small_table(tcap)]
    parts.append("<h2>Release timing per user (Table 5 style)</h2>")
    if not p.timing_tables:
        parts.append('<p class="warn">No run has release-timing rows (release_timing.json).</p>')
    for _label, tcap, t05 in p.timing_tables:
        parts.append(_small_table(tcap, timing_row_kinds()))
        if t05 is not None:
            parts.append(
                "<details><summary>same at the 0.5 threshold</summary>"
                + _small_table(t05, timing_row_kinds())
                + "</details>"
            )
    parts += [
        "<h2>Probability traces</h2>",
        f"<p>{_e(p.traces_caption)}</p>",
        _figure(p.traces_png, "probability traces", "no probability traces could be drawn"),
        *(f'<p class="warn">{_e(n)}</p>' for n in p.traces_notes),
    ]
    titles = {
        "guess_ratio": "Guess-ratio experiment (Fig. 15 style)",
        "demo_length": "Demonstration length",
    }
    for kind, title in titles.items():
        png, text = p.curves.get(kind, (None, f"No {kind} experiment in the sweep."))
        parts += [f"<h2>{_e(title)}</h2>", f"<p>{_e(text)}</p>"]
        if png:
            parts.append(_figure(png, title, ""))
    parts += ["<h2>Falling-object height limit</h2>", _heights(p)]
    parts += ['<h2 id="runs">Runs</h2>', _runs(p), "</body></html>"]
    return "\n".join(parts) + "\n"


def write_html(p: Page, path: str | os.PathLike[str]) -> Path:
    """Render and write the page atomically."""
    return write_text_atomic(Path(path), render(p))
