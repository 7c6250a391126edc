"""``gripnet split``: compute a train/test split of a dataset once and save it as hashed JSON.

gripnet split DATASET --kind location
gripnet split DATASET --kind known --seed 3 --folds 10 --out my_split.json
gripnet split DATASET --kind known_blocked --guard-s 0.5 --window 10:2
gripnet split DATASET --kind gesture --within user object
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gripnet.cli._common import ExtendAction

DESCRIPTION = """\
Compute a split once from the dataset's manifest, labels and a seed, and save it (default
DATASET/splits/KIND.json) with a content hash that every result trained on it records.
Kinds: known (stratified random frames within each recording, k folds: the paper's
protocol), known_blocked (contiguous time blocks per recording with a guard gap), location
(leave one grip location out within each user x object x gesture setting), gesture (leave one
gesture setting out within each user), user, object (leave one out over the dataset), group
(leave one value of --column out: any manifest column, extra ones such as session included).
Groups too small to split are listed, not dropped.
"""


def _window(text: str) -> dict[str, int]:
    try:
        k, _, stride = text.partition(":")
        out = {"k": int(k), "stride": int(stride or 1)}
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K or K:STRIDE, got {text!r}") from None
    return out


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "split",
        help="compute and save a train/test split (known, known_blocked, location, ...)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dataset", type=Path, metavar="DATASET", help="labelled dataset folder")
    from gripnet.data.splits import SPLIT_KINDS

    p.add_argument("--kind", required=True, choices=SPLIT_KINDS, help="what is held out")
    p.add_argument("--seed", type=int, default=0, help="seed for the known split (default 0)")
    p.add_argument("--folds", type=int, default=5, metavar="K", help="folds of known kinds")
    p.add_argument(
        "--guard-s",
        type=float,
        default=None,
        metavar="S",
        help="known_blocked: seconds of training dropped each side of a test block (default 1.0)",
    )
    p.add_argument(
        "--window",
        type=_window,
        default=None,
        metavar="K[:STRIDE]",
        help="known_blocked: make the guard at least this causal window's span",
    )
    p.add_argument(
        "--within",
        action=ExtendAction,
        nargs="*",
        default=None,
        metavar="COL",
        help="leave-one-out kinds: group columns to hold out within (default: the paper's)",
    )
    p.add_argument(
        "--column", default=None, metavar="COL", help="group kind: the column to hold out"
    )
    p.add_argument(
        "--out", type=Path, default=None, help="split file (default DATASET/splits/KIND.json)"
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a split file that holds another split of this dataset",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from gripnet.data.index import DatasetIndex
    from gripnet.data.splits import (
        DEFAULT_GUARD_S,
        load_split,
        make_split,
        save_split,
        split_write_lock,
    )
    from gripnet.errors import SplitError

    index = DatasetIndex.from_folder(args.dataset)
    split = make_split(
        index,
        args.kind,
        seed=args.seed,
        n_folds=args.folds,
        guard_s=DEFAULT_GUARD_S if args.guard_s is None else args.guard_s,
        window=args.window,
        within=args.within,
        column=args.column,
    )
    name = args.kind if args.column is None else f"{args.kind}-{args.column}"
    out = args.out if args.out is not None else args.dataset / "splits" / f"{name}.json"
    note = ""
    with split_write_lock(args.dataset, out):
        if out.is_file():
            # A split of this very dataset with other parameters is kept unless --force: results
            # made with it name its file. A stale split (other data) or a broken file is replaced.
            try:
                old = load_split(out)
            except SplitError as exc:
                note = f"replaced an unreadable split file ({exc})"
            else:
                if old.hash == split.hash:
                    note = "unchanged (the file already held this split)"
                elif old.dataset_hash != index.hash:
                    note = f"replaced a stale split made for other data ({old.dataset_hash[:12]})"
                elif not args.force:
                    raise SplitError(
                        f"{out}: already holds a different {old.kind} split of this dataset (hash "
                        f"{old.hash[:12]}); results made with it name this file: pass --force to "
                        "replace it or --out elsewhere"
                    )
                else:
                    note = f"replaced split {old.hash[:12]} (--force)"
        save_split(split, out)

    print(f"dataset   {args.dataset}  ({len(index)} recordings, hash {index.hash[:12]})")
    params = ", ".join(f"{k}={v}" for k, v in split.params.items())
    seed = "not used" if split.seed is None else split.seed
    print(f"split     {split.kind} ({split.level} level), seed {seed}, {params}")
    print(f"folds     {split.n_folds}")
    labelled = {r.id: r.labels >= 0 for r in index}
    n_labelled = {r.id: r.n_labelled for r in index}
    width = max(len(f.name) for f in split.folds)
    print(
        f"  {'#':>3}  {'fold':<{width}}  {'train rec':>9} {'train frames':>12}  {'test rec':>8} {'test frames':>11}"
    )
    for f in split.folds:
        n = {"train": [0, 0], "test": [0, 0]}
        if split.level == "recording":  # whole recordings: count without building masks
            for side, ids in (("train", f.train), ("test", f.test)):
                n[side] = [len(ids), sum(n_labelled[i] for i in ids)]
        else:
            for r in index:
                masks = split.fold_masks(f.index, r.id)
                for side, mask in zip(("train", "test"), masks, strict=True):
                    count = int(np.count_nonzero(mask & labelled[r.id]))
                    if count:
                        n[side][0] += 1
                        n[side][1] += count
        print(
            f"  {f.index:>3}  {f.name:<{width}}  {n['train'][0]:>9} {n['train'][1]:>12}  "
            f"{n['test'][0]:>8} {n['test'][1]:>11}"
        )
    if split.skipped:
        print(f"skipped   {len(split.skipped)} group(s) too small to split:")
        for s in split.skipped:
            group = ", ".join(f"{k}={v}" for k, v in s.group.items()) or "(all)"
            print(f"  {group}: {s.reason} [{len(s.recordings)} recording(s)]")
    else:
        print("skipped   none")
    print(f"saved     {out}" + (f"  [{note}]" if note else ""))
    print(f"hash      {split.hash}")
    return 0
