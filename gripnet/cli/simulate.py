"""``gripnet simulate``: virtual handover trials of an exported model (the paper's Table 3 test).

gripnet simulate --model models/site_a --n 50 --seed 0 [--out trials.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

DESCRIPTION = """\
Each trial is a fresh synthetic handover for the model's worker with a random object, grip
location and setting, streamed frame by frame through the controller; the virtual robot
releases when told. Reports the early, success and no-release rates and the reaction-time
percentiles beside the paper's 94 % / 2 % / 4 % and 0.986 ms. Synthetic: not comparable with
the paper's numbers, which are from real people.
"""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="virtual handover trials of an exported model through the controller",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--model", required=True, type=Path, metavar="DIR")
    p.add_argument("--n", type=int, default=50, help="number of trials")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--tolerance",
        type=float,
        default=0.5,
        help="seconds before the true release moment that still count as success",
    )
    p.add_argument("--threads", type=int, default=1, help="inference threads (default 1)")
    p.add_argument("--format", default=None, help="which exported file to run")
    p.add_argument("--out", type=Path, default=None, help="write the trials and summary as JSON")
    p.add_argument(
        "--allow-unqualified",
        action="store_true",
        help="run a model whose manifest says it did not qualify (it broke the early-release "
        "cap); every decision then carries the warning. For tests and demonstrations only",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from gripnet.atomic import write_json_atomic
    from gripnet.cli._common import progress_factory
    from gripnet.control.setup import limit_threads
    from gripnet.control.simulate import simulate
    from gripnet.deploy.loader import load_classifier

    limit_threads(args.threads)
    model = load_classifier(
        args.model, format=args.format, allow_unqualified=args.allow_unqualified
    )
    res = simulate(
        model,
        args.n,
        seed=args.seed,
        tolerance_s=args.tolerance,
        progress=progress_factory(args, "trials", unit="trial"),
    )
    r, rt, paper = res["rates"], res["reaction_ms"], res["paper"]
    print(
        f"model     {res['model']} ({res['format']}), worker {res['worker'] or 'all'}, {res['n']} trials (synthetic)"
    )
    print(f"{'':10}{'gripnet':>10}{'paper':>10}")
    for key in ("success", "early", "no_release"):
        print(f"{key:10}{100 * r[key]:9.1f}%{100 * paper[key]:9.1f}%")
    if rt["p50"] is not None:
        print(
            f"reaction  p50 {rt['p50']:.3f} ms, p99 {rt['p99']:.3f} ms (paper {paper['reaction_ms']} ms)"
        )
    if args.out:
        write_json_atomic(args.out, res)
        print(f"wrote     {args.out}")
    return 0
