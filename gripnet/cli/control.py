"""``gripnet control``: run an exported model as the release controller on a frame stream.

gripnet control --model models/site_a --source replay:datasets/synthetic_tiny/u1-... --speed max
gripnet control --model models/site_a --source replay:REC --sink decisions.jsonl --speed 1
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

DESCRIPTION = """\
Every --period seconds take the newest frames, check them, classify, apply the release policy
(k consecutive release decisions, optional minimum wait after first contact, latched) and emit
one JSON object per decision: t, decision (hold|release), p_release, latency_ms, warnings.
Anything in doubt (stale stream, dropped frames, NaN or out-of-range values, a layout
mismatch, a model error) gives hold and a warning. Sources: replay:PATH (a recording folder).
Sinks: stdout (default) or a file of JSON lines. For live drivers use the Python API
(gripnet.control.controller.ReleaseController.push / decide).
"""


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'max', got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"--speed must be > 0, got {text}")
    return v


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "control",
        help="run an exported model as the fail-safe release controller on a stream",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--model", required=True, type=Path, metavar="DIR")
    p.add_argument("--source", required=True, metavar="SOURCE", help="replay:PATH")
    p.add_argument("--sink", default="stdout", metavar="SINK", help="stdout or a file path")
    p.add_argument("--period", type=float, default=0.25, help="seconds between decisions")
    p.add_argument(
        "--speed", type=_speed, default=1.0, help="replay speed: X times real time, or max"
    )
    p.add_argument("--timeout", type=float, default=0.5, help="hold when the newest frame is older")
    p.add_argument(
        "--k",
        type=int,
        default=None,
        help="consecutive release decisions (default: manifest policy)",
    )
    p.add_argument(
        "--min-wait",
        type=float,
        default=None,
        help="seconds after first contact (default: manifest policy)",
    )
    p.add_argument(
        "--max-value",
        type=float,
        default=None,
        help="hold above this pressure (default: 2 x the training maximum)",
    )
    p.add_argument(
        "--format", default=None, help="which exported file to run (default: the manifest's)"
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from gripnet.control.controller import ReleaseController, recording_frames, run_replay
    from gripnet.control.setup import controller_config, open_replay
    from gripnet.deploy.loader import load_classifier
    from gripnet.errors import GripnetError

    if not args.source.startswith("replay:"):
        raise GripnetError(f"--source {args.source!r}: expected replay:PATH")
    model = load_classifier(args.model, format=args.format)
    frames, layout = open_replay(Path(args.source[len("replay:") :]))
    cfg = controller_config(
        model.manifest,
        period_s=args.period,
        timeout_s=args.timeout,
        k_consecutive=args.k,
        min_wait_s=args.min_wait,
        max_value=args.max_value,
    )
    controller = ReleaseController(model, cfg)
    controller.check_source_layout(layout)
    out = sys.stdout if args.sink == "stdout" else open(args.sink, "w", encoding="utf-8")  # noqa: SIM115
    try:

        def sink(d: dict[str, Any]) -> None:
            out.write(json.dumps(d) + "\n")
            out.flush()

        run_replay(controller, recording_frames(frames, layout.fps), sink, speed=args.speed)
    finally:
        if out is not sys.stdout:
            out.close()
    return 0
