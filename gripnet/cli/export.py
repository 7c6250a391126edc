"""``gripnet export``: a sweep's winner (or a named run's model) as a verified deployable folder.

gripnet export multirun/2026-12-15/10-00-00 --out models/site_a
gripnet export outputs/.../svm_location --worker u2 --out models/u2
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

DESCRIPTION = """\
Refit the model that `gripnet report SWEEP` named in SWEEP/report/winner.json (SWEEP/winner.json
for older sweeps), or the model of a run folder, on all data in its scope (the run's dataset,
or one worker's recordings with --worker), choose the capped operating threshold on held-back
validation recordings, and write model.onnx (every model: ONNX Runtime, no Python needed),
model.ts and model.pt2 (torch models) or model.npz (the compiled RBF SVM, plain arrays), a
model card (MODEL_CARD.md and MODEL_CARD.html) and manifest.json into OUT.versions/vN; once
every file is verified, OUT becomes a symlink to it in one atomic step (a complete export is
at OUT at every instant; the version before is kept). The manifest's default_format (npz for
the SVM, onnx otherwise) runs no pickle. OUT must be new, empty or an earlier export: anything else is refused. The manifest
says whether the model qualified (a sweep's winner does; a run folder does when its test
early-release rate met its cap); the controller refuses one that did not unless told
--allow-unqualified. Load it with gripnet.deploy.load_classifier(OUT). --format skops adds
model.skops (loaded with an explicit trusted-types list), --format joblib adds model.joblib
(scikit-learn models only). model.joblib is a pickle: load only exports you trust;
load_classifier refuses a file whose SHA-256 differs from its manifest.
"""

PICKLE_WARNING = (
    "model.joblib is a pickle: load only exports you trust (the default format of this export "
    "does not need it)"
)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "export",
        help="refit and export a sweep's winner or a run's model (ONNX, NumPy, TorchScript, "
        "torch.export)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="SWEEP_OR_RUN_DIR", type=Path)
    p.add_argument("--out", required=True, type=Path, metavar="MODELS_DIR")
    p.add_argument("--worker", metavar="ID", help="fit on this worker's recordings only")
    p.add_argument(
        "--format",
        action="append",
        choices=("skops", "joblib"),
        default=[],
        dest="formats",
        help="also write model.skops or model.joblib (scikit-learn models; repeatable)",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from gripnet.deploy.export import export_model
    from gripnet.deploy.manifest import PICKLE_FORMATS

    trainer = {"progress_bar": not args.quiet}
    manifest = export_model(
        args.source, args.out, worker=args.worker, trainer=trainer, formats=args.formats
    ).manifest
    m, val = manifest["model"], manifest["validation"]
    files = ", ".join(
        f"{e['file']} ({e['bytes'] / 1e3:.0f} kB)" for e in manifest["files"].values()
    )
    where = os.path.realpath(args.out)
    print(f"exported  {m['name']} ({m['kind']}) -> {args.out} ({where})")
    print(f"files     {files}, manifest.json, MODEL_CARD.md, MODEL_CARD.html")
    print(f"default   {manifest['default_format']} (runs without pickle)")
    if any(f in manifest["files"] for f in PICKLE_FORMATS):
        print(f"warning   {PICKLE_WARNING}", file=sys.stderr)
    print(f"window    k={manifest['window']['k']} stride={manifest['window']['stride']}")
    cap = manifest["threshold_rule"]["max_early_release"]
    rule = manifest["threshold_rule"]
    print(
        f"threshold {manifest['threshold']:.4f} (early release <= {cap:g} on {rule['chosen_on']})"
    )
    if "capped" in val:
        c = val["capped"]
        print(
            "validation "
            + json.dumps(
                {
                    k: round(c[k], 4) if c[k] is not None else None
                    for k in ("accuracy", "early_release_rate", "no_release_rate")
                }
            )
        )
    if manifest["qualified"]:
        print(f"qualified yes: {manifest['qualified_reason']}")
    else:
        print(
            f"qualified NO: {manifest['qualified_reason']}; gripnet control, simulate and "
            "ros-node refuse it without --allow-unqualified",
            file=sys.stderr,
        )
    if manifest["training_data"]["synthetic"]:
        print("note      trained on synthetic data")
    return 0
