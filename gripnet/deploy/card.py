"""``MODEL_CARD.md`` (and ``MODEL_CARD.html``) of an export: one page for a site engineer.

The card is generated from the export's ``manifest.json`` and the run's ``metrics.json``,
never written by hand: what the model is and its operating threshold in plain words, the
data it was trained on, how it was validated (the split, what was unseen, the safety gate's
per-handover numbers with their bounds and worst fold), the release policy, where it may and
must not be used, the ISO/TS 15066 height limits for the objects it was trained on, and the
versions and hashes that identify it. Markdown and HTML are rendered from the same blocks, so
they cannot say different things.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gripnet.atomic import write_text_atomic
from gripnet.schemas.metrics import CAPPED

CARD_FILE = "MODEL_CARD.md"
CARD_HTML = "MODEL_CARD.html"

# A block: ("h1" | "h2" | "p" | "warn", text), ("ul", [items]) or ("table", header, rows).
Block = tuple[Any, ...]


def _pct(v: Any, digits: int = 1) -> str:
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
        return "n/a"
    return f"{100 * v:.{digits}f} %"


def _num(v: Any, fmt: str = ".4g") -> str:
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
        return "n/a"
    return format(v, fmt)


def _what_it_is(m: Mapping[str, Any]) -> list[Block]:
    model, w, lay = m["model"], m["window"], m["layout"]
    fps = float(lay.get("fps") or 0) or math.nan
    history = (int(w["span"]) - 1) / fps if math.isfinite(fps) else math.nan
    thr = float(m["threshold"])
    rule = m.get("threshold_rule") or {}
    cap = rule.get("max_early_release")
    out: list[Block] = [
        ("h2", "What the model is"),
        (
            "p",
            f"Model '{model['name']}' ({model['kind']}): a classifier that reads the tactile glove's "
            f"pressure maps and says whether the worker's grip is firm enough for the robot to "
            f"let go (class 'release') or not yet ('hold'). It sees the last {w['span']} "
            f"frame(s) ({_num(history, '.2f')} s at {_num(fps, 'g')} Hz): {w['k']} frame(s) "
            f"{w['stride']} frame(s) apart.",
        ),
        (
            "p",
            f"Operating threshold: {thr:.4f}. A frame counts as 'release' only when the model's "
            f"probability of release is at least {thr:.4f}; the robot lets go only when the "
            "release policy below also agrees. The threshold was chosen on "
            f"{rule.get('chosen_on') or 'data the manifest does not name'}, as the lowest one "
            f"that kept early releases within {_pct(cap, 2)}.",
        ),
    ]
    if m.get("qualified"):
        out.append(("p", f"Qualified for deployment: yes ({m.get('qualified_reason') or ''})."))
    else:
        out.append(
            (
                "warn",
                "NOT QUALIFIED for deployment: "
                f"{m.get('qualified_reason') or 'no reason recorded'}. The controller refuses "
                "it unless told --allow-unqualified; use it for tests and demonstrations only.",
            )
        )
    return out


def _training_data(m: Mapping[str, Any]) -> list[Block]:
    td, lay = m["training_data"], m["layout"]
    out: list[Block] = [("h2", "Training data")]
    if td.get("synthetic"):
        synth = td.get("synth") or {}
        out.append(
            (
                "warn",
                "SYNTHETIC: trained on generated recordings"
                + (f" (generator {synth.get('generator')})" if synth.get("generator") else "")
                + ", not on real demonstrations. Its numbers say nothing about real handovers.",
            )
        )
    else:
        out.append(("p", "Real recordings (the dataset has no synth.json)."))
    objects = td.get("objects") or {}
    items = [
        f"dataset: {td.get('dataset')}",
        f"worker: {td.get('worker') or 'all workers of the dataset'}",
        f"users: {', '.join(td.get('users') or []) or 'not recorded'}",
        "objects: "
        + (
            ", ".join(
                f"{name} ({_num(o.get('mass_kg'), 'g')} kg, {o.get('recordings')} recording(s), "
                f"locations {', '.join(str(v) for v in o.get('locations') or [])})"
                for name, o in objects.items()
            )
            or "not recorded"
        ),
        f"grip settings: {', '.join(td.get('settings') or []) or 'not recorded'}",
        f"recordings: {td.get('n_recordings')}; frames: {td.get('n_frames', 'not recorded')}; "
        f"training samples: {td.get('n_train_samples')} (every {td.get('time_subsample')} "
        "frame(s))",
        f"glove layout: {lay.get('name')}, grid {lay['shape'][0]} x {lay['shape'][1]}, "
        f"{sum(row.count('1') for row in lay.get('mask') or [])} real sensels, "
        f"{len(lay.get('regions') or {})} regions, {lay.get('units')} at {_num(lay.get('fps'), 'g')} Hz "
        f"(mask SHA-256 {str(lay.get('mask_sha256'))[:16]}...)",
    ]
    val = (m.get("validation") or {}).get("recordings") or []
    items.append(
        f"held back from fitting to choose the threshold: {len(val)} recording(s)"
        + (f" ({', '.join(val)})" if val else "")
    )
    out.append(("ul", items))
    return out


def _validation(m: Mapping[str, Any], metrics: Mapping[str, Any]) -> list[Block]:
    split = metrics.get("split") or (m.get("selection") or {}).get("split")
    folds = metrics.get("folds") or []
    # The fold's name says what was held out and within which group (a bare held-out value
    # such as location 0 says neither, and 0 is falsy).
    held = [
        str(f.get("name") if f.get("name") is not None else f.get("held_out"))
        for f in folds
        if isinstance(f, Mapping)
    ]
    out: list[Block] = [("h2", "How it was validated")]
    out.append(
        (
            "p",
            f"Split: {split or 'not recorded'} (split file SHA-256 "
            f"{str(m.get('split_hash'))[:16]}...). Each of its {len(folds)} test fold(s) holds "
            f"out {split or 'a group'} values the fold's model never saw in training"
            + (f": {'; '.join(held)}." if held else "."),
        )
    )
    skipped = metrics.get("skipped_groups") or []
    if skipped:
        out.append(
            (
                "p",
                f"{len(skipped)} group(s) could not be tested on an unseen {split} (for "
                "example an object recorded at one location only) and are not in these numbers.",
            )
        )
    gate = m.get("safety_gate")
    if gate and gate.get("n"):
        counts, rates, ci = (
            gate.get("counts") or {},
            gate.get("rates") or {},
            gate.get("ci95") or {},
        )
        rows = []
        for o in ("success", "early", "late", "no_release"):
            lo, hi = (list(ci.get(o) or []) + [math.nan, math.nan])[:2]
            rows.append(
                [o, str(counts.get(o, "n/a")), _pct(rates.get(o)), f"{_pct(lo)} - {_pct(hi)}"]
            )
        worst = gate.get("worst_fold") or {}
        out.append(
            (
                "p",
                f"Safety gate (gate '{gate.get('gate')}', cap {_pct(gate.get('cap'), 2)}): "
                f"{gate['n']} test handovers on unseen {gate.get('split') or split}, each replayed "
                "through the release policy and graded once, pooled over the folds.",
            )
        )
        out.append(("table", ["outcome", "handovers", "rate", "95 % interval"], rows))
        items = [
            f"early release: upper 95 % bound {_pct(gate.get('early_upper95'), 2)}",
            f"worst fold: {worst.get('name') or worst.get('fold')} with "
            f"{worst.get('early')}/{worst.get('n')} early ({_pct(worst.get('early_rate'))})"
            if worst
            else "worst fold: not recorded",
        ]
        if gate.get("trials_to_certify"):
            items.append(
                f"handovers with no early release needed before the bound is within the cap: "
                f"{gate['trials_to_certify']}"
            )
        out.append(("ul", items))
    else:
        out.append(
            (
                "warn",
                "No per-handover test outcomes were recorded for this run (an older run): "
                "nothing here shows how often it releases early per handover.",
            )
        )
    agg = metrics.get("aggregate") or {}
    capped = agg.get(CAPPED) or {}
    if capped:
        out.append(
            (
                "p",
                "Frame level (secondary) at the capped threshold: accuracy "
                f"{_pct(capped.get('accuracy'))}, early-release rate "
                f"{_pct(capped.get('early_release_rate'), 2)}, no-release rate "
                f"{_pct(capped.get('no_release_rate'))}.",
            )
        )
    return out


def _policy(m: Mapping[str, Any]) -> list[Block]:
    p = m.get("policy") or {}
    td = m["training_data"]
    items = [
        f"a decision every {p.get('period_s', 'n/a')} s on the newest frames",
        f"release after {p.get('k_consecutive', 'n/a')} consecutive 'release' decisions",
        f"never sooner than {p.get('min_wait_s', 'n/a')} s after first contact (contact: the "
        f"pressure sum reaches {_num(td.get('contact_level'), '.4g')} {m['layout'].get('units')})",
        "hold on anything it cannot trust: stale, missing, NaN or out-of-range frames, a model "
        "that does not load, a glove layout that does not match",
    ]
    return [("h2", "Release policy"), ("ul", items)]


def _use(m: Mapping[str, Any], metrics: Mapping[str, Any]) -> list[Block]:
    td, lay = m["training_data"], m["layout"]
    objects = td.get("objects") or {}
    heaviest = max(objects.items(), key=lambda kv: kv[1].get("mass_kg") or 0.0, default=None)
    split = metrics.get("split") or (m.get("selection") or {}).get("split")
    intended = (
        f"Handing the trained objects ({', '.join(objects) or 'see above'}) to "
        f"{('worker ' + td['worker']) if td.get('worker') else 'the trained users'} "
        f"({', '.join(td.get('users') or []) or 'see above'}), wearing the same glove ({lay.get('name')}, {lay.get('units')}, {_num(lay.get('fps'), 'g')} Hz), "
        "in the trained grip settings, with the release policy above."
    )
    must_not = [
        "with another glove or sensor layout: the loader refuses a different grid, mask, "
        "units or frame rate, and a different glove of the same layout was never tested",
        "for objects it was not trained on that are heavier than the heaviest trained one"
        + (f" ({heaviest[0]}, {_num(heaviest[1].get('mass_kg'), 'g')} kg)" if heaviest else ""),
        f"as evidence for generalisation it was not tested on: it was validated on unseen "
        f"{split or 'groups'} only",
        "above the ISO/TS 15066 height limits below, whatever its early-release rate",
    ]
    if td.get("synthetic"):
        must_not.insert(0, "for real handovers: it was trained on synthetic data only")
    if not m.get("qualified"):
        must_not.insert(0, "at all outside tests: it did not qualify")
    return [
        ("h2", "Intended use"),
        ("p", intended),
        ("h2", "Where it must not be used"),
        ("ul", must_not),
    ]


def _heights(m: Mapping[str, Any]) -> list[Block]:
    from gripnet.safety import format_height, strict_limit

    objects = m["training_data"].get("objects") or {}
    out: list[Block] = [("h2", "ISO/TS 15066 height limits for the trained objects")]
    rows, notes = [], set()
    for name, o in objects.items():
        mass = o.get("mass_kg")
        if not isinstance(mass, int | float) or mass <= 0:
            rows.append([name, "mass unknown", "n/a", "n/a"])
            continue
        anywhere = strict_limit(mass)
        overhead = strict_limit(mass, ["skull_forehead"])
        for lim in (anywhere, overhead):
            if lim.warning:
                notes.add(lim.warning)
        rows.append(
            [
                name,
                f"{mass:g}",
                f"{format_height(float(anywhere.height_m))} ({anywhere.region.name})",
                f"{format_height(float(overhead.height_m))}",
            ]
        )
    if not rows:
        out.append(("p", "The manifest names no trained object (an older export)."))
        return out
    out.append(
        (
            "p",
            "h_max = E / (m g): the highest point above a body region from which the object may "
            "fall, with E the region's permissible energy from ISO/TS 15066:2016 Annex A "
            "(Tables A.2, A.3), rounded down to the millimetre.",
        )
    )
    out.append(
        (
            "table",
            ["object", "mass (kg)", "h_max, any region (m)", "h_max, over skull/forehead (m)"],
            rows,
        )
    )
    for note in sorted(notes):
        out.append(("warn", note))
    return out


def _versions(m: Mapping[str, Any]) -> list[Block]:
    td = m["training_data"]
    rows = [
        [fmt, e["file"], str(e["sha256"]), str(e.get("bytes", ""))] for fmt, e in m["files"].items()
    ]
    items = [f"{k} {v}" for k, v in sorted((m.get("versions") or {}).items())]
    items += [
        f"default format: {m['default_format']} (runs without pickle)",
        f"dataset index hash: {td.get('index_hash')}",
        f"frames SHA-256: {td.get('frames_sha256')}",
        f"split hash: {m.get('split_hash')}",
        f"exported: {m.get('created')} from {(m.get('selection') or {}).get('run_dir')}",
    ]
    return [
        ("h2", "Versions and hashes"),
        ("table", ["format", "file", "SHA-256", "bytes"], rows),
        ("ul", items),
    ]


def card_blocks(manifest: Mapping[str, Any], metrics: Mapping[str, Any]) -> list[Block]:
    """The card's content, in order, from the manifest and the run's metrics."""
    m = manifest
    title = f"Model card: {m['model']['name']}"
    if m["training_data"].get("worker"):
        title += f" for worker {m['training_data']['worker']}"
    return [
        ("h1", title),
        (
            "p",
            "Generated by gripnet from this folder's manifest.json and the run's metrics.json; "
            "do not edit it by hand (export again instead).",
        ),
        *_what_it_is(m),
        *_training_data(m),
        *_validation(m, metrics),
        *_policy(m),
        *_use(m, metrics),
        *_heights(m),
        *_versions(m),
    ]


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def render_markdown(blocks: Sequence[Block]) -> str:
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind == "h1":
            out += [f"# {b[1]}", ""]
        elif kind == "h2":
            out += [f"## {b[1]}", ""]
        elif kind == "p":
            out += [b[1], ""]
        elif kind == "warn":
            out += [f"> **Warning:** {b[1]}", ""]
        elif kind == "ul":
            out += [f"- {item}" for item in b[1]] + [""]
        elif kind == "table":
            header, rows = b[1], b[2]
            out.append("| " + " | ".join(_md_cell(h) for h in header) + " |")
            out.append("|" + "---|" * len(header))
            out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
            out.append("")
    return "\n".join(out)


def render_html(blocks: Sequence[Block]) -> str:
    e = html.escape
    title = next((b[1] for b in blocks if b[0] == "h1"), "Model card")
    out = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{e(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
        "table{border-collapse:collapse}td,th{border:1px solid #999;padding:.2em .5em}"
        ".warn{background:#fee;border-left:4px solid #c00;padding:.4em}</style>",
        "</head><body>",
    ]
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "p"):
            out.append(f"<{kind}>{e(b[1])}</{kind}>")
        elif kind == "warn":
            out.append(f"<p class='warn'><strong>Warning:</strong> {e(b[1])}</p>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{e(i)}</li>" for i in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{e(h)}</th>" for h in b[1])
            body = "".join(
                "<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in row) + "</tr>" for row in b[2]
            )
            out.append(f"<table><tr>{head}</tr>{body}</table>")
    out.append("</body></html>")
    return "\n".join(out)


def write_model_card(
    folder: str | Path, manifest: Mapping[str, Any], metrics: Mapping[str, Any]
) -> tuple[Path, Path]:
    """Write ``MODEL_CARD.md`` and ``MODEL_CARD.html`` into ``folder`` (atomically each)."""
    blocks = card_blocks(manifest, metrics)
    folder = Path(folder)
    md = write_text_atomic(folder / CARD_FILE, render_markdown(blocks))
    page = write_text_atomic(folder / CARD_HTML, render_html(blocks))
    return md, page
