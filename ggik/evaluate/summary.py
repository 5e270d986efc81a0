"""``python -m ggik.evaluate.summary DIR``: Table II from the runs of an evaluate multirun.

``python -m ggik.evaluate -m ckpt=a.ckpt,b.ckpt`` writes one ``summary.json`` per job under
``multirun/evaluate/<date>/<time>/<job>/``; this gathers every ``summary.json`` below ``DIR``
into ``table_ii.md`` and ``table_ii.csv`` in ``DIR``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .cli import SUMMARY_NAME
from .report import table_ii_markdown, table_ii_rows, write_csv

__all__ = ["collect", "main"]


def collect(root: Path) -> list[dict]:
    """Entries of every ``summary.json`` below ``root``, in path order."""
    entries = []
    for path in sorted(Path(root).rglob(SUMMARY_NAME)):
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path} is not a readable summary ({exc})") from None
        for entry in data.get("entries", []):
            entry = dict(entry)
            entry["label"] = f"{entry['label']} ({path.parent.name})"
            entries.append(entry)
    return entries


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ggik.evaluate.summary", description=__doc__)
    parser.add_argument("root", type=Path, help="a multirun directory of ggik.evaluate")
    args = parser.parse_args(argv)
    if not args.root.is_dir():
        print(f"ggik.evaluate.summary: error: {args.root} is not a directory", file=sys.stderr)
        return 2
    entries = collect(args.root)
    if not entries:
        print(f"ggik.evaluate.summary: error: no {SUMMARY_NAME} below {args.root}", file=sys.stderr)
        return 2
    md = table_ii_markdown(entries)
    (args.root / "table_ii.md").write_text(md + "\n")
    write_csv(table_ii_rows(entries), args.root / "table_ii.csv")
    print(md)
    print(f"wrote {args.root / 'table_ii.md'} and table_ii.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
