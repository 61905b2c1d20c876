"""``debspring view DIR``: write DIR/viewer.html for a run directory written earlier.

Exit status 0 with the page's path and size printed, 2 with one line naming what is
missing when DIR holds no run (no cards.pvd listing frames; no summary.json and no
``--scene`` to say what the cards are).
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    """Add the ``view`` subcommand to the ``debspring`` subparsers ``sub``."""
    vp = sub.add_parser("view", help="write viewer.html for a run directory written earlier")
    vp.add_argument("dir", help="a card spring output directory (cards.pvd, frames/, summary.json)")
    vp.add_argument("--out", default=None, help="page to write (default DIR/viewer.html)")
    vp.add_argument("--scene", default=None,
                    help="the scene that ran (TOML file or built-in name), for a run killed "
                         "before it wrote summary.json")


def main(args: argparse.Namespace) -> int:
    """Run ``debspring view`` with parsed ``args``; returns the exit status."""
    from ..scene import SceneError, load_scene
    from . import ViewerError, build_viewer
    try:
        scene = load_scene(args.scene) if args.scene else None
        path = build_viewer(args.dir, args.out, scene)
    except (ViewerError, SceneError, FileNotFoundError) as exc:
        print(f"debspring: error: {exc}", file=sys.stderr)
        return 2
    print(f"{path} ({path.stat().st_size / 1e6:.2f} MB): open it in a browser, no server needed")
    return 0
