"""Write the JSON Schema of every file gripnet writes and reads into ``docs/schemas/``.

    python scripts/gen_schemas.py            # regenerate docs/schemas/
    python scripts/gen_schemas.py --out DIR  # somewhere else (tests compare with the committed)

One ``NAME.schema.json`` per file schema of :data:`gripnet.schemas.FILE_SCHEMAS`, with sorted
keys so that a change to a model shows as a small diff. Files in the folder that no schema
writes are removed: a schema that was dropped must not stay documented.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gripnet.atomic import write_text_atomic
from gripnet.schemas import FILE_SCHEMAS, json_schema_text

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "schemas"
SUFFIX = ".schema.json"


def generate(out: Path) -> list[Path]:
    """Write every schema into ``out``; return the files written."""
    out.mkdir(parents=True, exist_ok=True)
    written = [
        write_text_atomic(out / f"{m.schema_name}{SUFFIX}", json_schema_text(m))
        for m in FILE_SCHEMAS
    ]
    for stale in set(out.glob(f"*{SUFFIX}")) - set(written):
        stale.unlink()
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder (default docs/schemas)")
    args = ap.parse_args(argv)
    for path in generate(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
