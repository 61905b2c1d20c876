"""``debspring view DIR``: write DIR/viewer.html for a run directory written earlier.

Exit status 0 with the page's path and size printed, 2 with one line naming what is
missing when DIR holds no run (no cards.pvd listing frames, no summary.json).
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    """Add the ``view`` subcommand to the ``debspring`` subparsers ``sub``."""
    vp = sub.add_parser("view", help="write viewer.html for a run directory written earlier")
    vp.add_argument("dir", help="a card spring output directory (cards.pvd, frames/, summary.json)")
    vp.add_argument("--out", default=None, help="page to write (default DIR/viewer.html)")


def main(args: argparse.Namespace) -> int:
    """Run ``debspring view`` with parsed ``args``; returns the exit status."""
    from . import ViewerError, build_viewer
    try:
        path = build_viewer(args.dir, args.out)
    except ViewerError as exc:
        print(f"debspring: error: {exc}", file=sys.stderr)
        return 2
    print(f"{path} ({path.stat().st_size / 1e6:.2f} MB): open it in a browser, no server needed")
    return 0
