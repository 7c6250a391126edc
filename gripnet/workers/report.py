"""``gripnet worker report``: one HTML page a site engineer can read, with PNG figures.

What it says, in plain words: which model the robot uses and how sure it must be before it
lets go; how often it was right and how often it would have let go too early on grip
locations and gestures it had not seen; the worker's waiting time after first contact and
the minimum wait recommended for the controller; each demonstration's pressure trace with its
labels and command; and what to record next.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from gripnet.atomic import write_text_atomic
from gripnet.data.index import DatasetIndex
from gripnet.workers.registry import Worker
from gripnet.workers.train import last_summary, readiness

# The recommended minimum wait is this percentile of the worker's waiting times: a wait they
# almost always take anyway, so it rarely delays a handover, yet catches a hasty model.
MIN_WAIT_PERCENTILE = 10
WEAK_ACCURACY = 0.9
REPORT_FILE = "report.html"


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _traces(worker: Worker, index: DatasetIndex, out: Path) -> str:
    """One panel per demonstration: pressure sum, hold/release labels, command, contact."""
    from gripnet.atomic import savefig_atomic
    from gripnet.pressure import pressure_sum
    from gripnet.recording import read_meta

    plt = _plt()
    n = len(index)
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 2.2 * rows), dpi=100, squeeze=False)
    for ax, r in zip(axes.ravel(), index.recordings, strict=False):
        frames = r.frames.read(0, r.n_frames)
        psum = pressure_sum(frames, index.layout)
        t = np.arange(r.n_frames) / r.fps
        ax.plot(t, psum, lw=0.8, color="#333")
        for label, color in ((0, "#1e88e5"), (1, "#e53935")):
            m = r.labels == label
            ax.fill_between(t, 0, psum.max() or 1, where=m, color=color, alpha=0.12, lw=0)
        events = read_meta(index.root / r.row.path).get("events") or {}
        if events.get("command_s") is not None:
            ax.axvline(events["command_s"], color="#e53935", ls="--", lw=1)
        if events.get("contact_s") is not None:
            ax.axvline(events["contact_s"], color="#43a047", ls=":", lw=1)
        ax.set_title(f"{r.id}", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.supxlabel(
        "time (s)   blue: hold   red: release   dashed: command   dotted: first contact", fontsize=8
    )
    fig.supylabel("pressure sum", fontsize=8)
    fig.tight_layout()
    path = out / "demonstrations.png"
    try:
        savefig_atomic(fig, path)
    finally:
        plt.close(fig)
    return path.name


def _fold_rows(run_dir: Path, split: str) -> list[dict[str, Any]]:
    m = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
    rows = []
    for f in m["folds"]:
        c = f["capped"]
        name = f["name"].split("/")
        where = ", ".join(p for p in name if not p.startswith("user="))
        rows.append(
            {
                "what": where.replace("_", " "),
                "accuracy": c.get("accuracy"),
                "early_release": c.get("early_release_rate"),
                "n_test": f["n_test"],
                "split": split,
            }
        )
    return rows


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:.1f} %"


def _copy_card(worker: Worker, version: str, out: Path) -> str | None:
    """The version's MODEL_CARD.html (written by its export) beside the report, or None."""
    from gripnet.deploy.card import CARD_HTML

    src = worker.models / version / CARD_HTML
    if not src.is_file():
        return None  # exported before exports had cards
    name = f"MODEL_CARD_{version}.html"
    write_text_atomic(out / name, src.read_text(encoding="utf-8"))
    return name


def write_report(worker: Worker) -> Path:
    """Write ``REGISTRY/NAME/report/report.html`` (and its PNGs) atomically; return its path."""
    from gripnet.profiling import plot_waiting_times, profile_dataset

    out = worker.report_dir
    out.mkdir(parents=True, exist_ok=True)
    index = DatasetIndex.from_folder(worker.dataset)
    ready = readiness(index)
    summary = last_summary(worker)
    profile = profile_dataset(worker.dataset)
    waits = np.array([p.waiting_s for p in profile if p.waiting_s is not None])
    plot_waiting_times(
        profile, out / "waiting_time.png", title=f"{worker.name}: waiting time after first contact"
    )
    traces = _traces(worker, index, out)
    synthetic = any(p.true_command_s is not None for p in profile)
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>gripnet worker {e(worker.name)}</title>",
        "<style>body{font-family:system-ui,sans-serif;max-width:1000px;margin:1.5em auto;padding:0 1em;"
        "line-height:1.45;color:#222}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
        "padding:.2em .6em;text-align:left}.bad{background:#fdecea;padding:.5em}.ok{background:#e8f5e9;"
        "padding:.5em}.note{color:#555;font-size:.9em}img{max-width:100%}</style></head><body>",
        f"<h1>Worker {e(worker.name)}</h1>",
        f"<p class='note'>{len(index)} demonstration(s); report written "
        f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC.</p>",
    ]
    if synthetic:
        parts.append(
            "<p class='bad'><b>Synthetic demonstrations</b>: these numbers check the software, not a real worker.</p>"
        )
    parts.append("<h2>The model the robot uses</h2>")
    if summary is None:
        parts.append(
            "<p class='bad'>No model yet. Run <code>gripnet worker train "
            f"{e(worker.name)}</code> once the demonstrations below are enough.</p>"
        )
    else:
        thr = float(summary["threshold"])
        sure = (
            "never (no safe setting was found)" if thr > 1 else f"at least {100 * thr:.0f} % sure"
        )
        parts.append(
            f"<p>Version <b>{e(summary['version'])}</b>, a <b>{e(summary['model'])}</b> model. The robot "
            f"lets go when the model is {sure} that the grip is firm, two checks in a row "
            "(checks every 0.25 s).</p>"
        )
        cls = "ok" if summary["qualified"] else "bad"
        parts.append(f"<p class='{cls}'>Why this model: {e(summary['why'])}.</p>")
        card = _copy_card(worker, summary["version"], out)
        if card is not None:
            parts.append(
                f"<p>Its model card (training data, validation, where it must not be used, "
                f"height limits): <a href='{e(card)}'>{e(card)}</a>.</p>"
            )
        rows = []
        for key, run in summary["runs"].items():
            model, split = key.split("/")
            if model == summary["model"]:
                rows += _fold_rows(Path(run), split)
        if rows:
            parts.append(
                "<h3>On grip locations and gestures it had not seen</h3><p>Each row is a test on "
                "demonstrations the model did not learn from. <i>Right</i>: share of moments it judged "
                "correctly. <i>Too early</i>: share of moments while the worker was still holding "
                "loosely in which it would have let go.</p><table><tr><th>held out</th><th>right</th>"
                "<th>too early</th><th>moments</th></tr>"
            )
            for r in rows:
                flag = (
                    " style='background:#fdecea'"
                    if (r["accuracy"] or 0) < WEAK_ACCURACY
                    or (r["early_release"] or 0) > summary["cap"]
                    else ""
                )
                parts.append(
                    f"<tr{flag}><td>{e(r['what'])}</td><td>{_pct(r['accuracy'])}</td>"
                    f"<td>{_pct(r['early_release'])}</td><td>{r['n_test']}</td></tr>"
                )
            parts.append("</table>")
    parts.append("<h2>Waiting time</h2>")
    if waits.size:
        rec = float(np.percentile(waits, MIN_WAIT_PERCENTILE))
        parts.append(
            f"<p>After first touching the object, {e(worker.name)} waited {np.median(waits):.2f} s "
            f"(median of {waits.size}) before saying the command. Recommended minimum wait for the "
            f"controller: <b>{rec:.2f} s</b> (<code>gripnet control --min-wait {rec:.2f}</code>): "
            "the robot will not let go sooner after first contact, whatever the model says.</p>"
        )
    else:
        parts.append(
            "<p class='bad'>No demonstration with both a first contact and a command yet.</p>"
        )
    parts.append("<img src='waiting_time.png' alt='waiting time'>")
    parts.append("<h2>What to record next</h2>")
    advice = list(ready.advice)
    if summary is not None:
        for key, run in summary["runs"].items():
            model, split = key.split("/")
            if model != summary["model"]:
                continue
            for r in _fold_rows(Path(run), split):
                if (r["accuracy"] or 0) < WEAK_ACCURACY or (r["early_release"] or 0) > summary[
                    "cap"
                ]:
                    advice.append(
                        f"another demonstration with {r['what']}: the model is weak there ({_pct(r['accuracy'])} right, {_pct(r['early_release'])} too early)"
                    )
    parts.append(
        "<ul>" + "".join(f"<li>{e(a)}</li>" for a in advice) + "</ul>"
        if advice
        else "<p class='ok'>Nothing missing: every object and setting has several grip locations.</p>"
    )
    parts.append("<h2>Demonstrations</h2><img src='" + traces + "' alt='pressure traces'>")
    parts.append("</body></html>")
    return write_text_atomic(out / REPORT_FILE, "\n".join(parts))
