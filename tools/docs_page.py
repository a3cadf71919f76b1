"""The command line shared by the scripts that generate docs pages (make_cli_reference.py,
make_vehicle_reference.py): write the page, or with ``--check`` only compare it."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path


def write_or_check(render: Callable[[], str], default_out: Path, description: str,
                   argv: list[str] | None = None) -> int:
    """Write ``render()`` to ``--out`` (default ``default_out``); ``--check``: exit status 1
    when the file differs from a fresh rendering, 0 when it is up to date."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", type=Path, default=default_out, help="the page to write")
    ap.add_argument("--check", action="store_true",
                    help="only compare: exit 1 when the page differs from a fresh one")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        same = args.out.is_file() and args.out.read_text(encoding="utf-8") == text
        print(f"{args.out}: {'up to date' if same else 'out of date'}")
        return 0 if same else 1
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0
