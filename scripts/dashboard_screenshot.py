"""Render a recorded trace's frame into docs/: an SVG (rich's export) and plain text.

forage up --no-dash --trace run.trace
python scripts/dashboard_screenshot.py run.trace --at 0.6 --width 120 --height 36
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from rich.console import Console  # noqa: E402

from dashboard.live import apply_message  # noqa: E402
from dashboard.render import render_dashboard  # noqa: E402
from dashboard.replay import frames  # noqa: E402
from dashboard.state import DashState  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trace")
    ap.add_argument("--at", type=float, default=0.6, help="fraction of the trace to replay")
    ap.add_argument("--width", type=int, default=120)
    ap.add_argument("--height", type=int, default=36)
    ap.add_argument("--out", default="docs/dashboard")
    args = ap.parse_args()
    state = DashState()
    items = list(frames(args.trace))
    for _, kind, payload in items[: int(len(items) * args.at)]:
        apply_message(state, kind, payload)
    console = Console(record=True, width=args.width, height=args.height)
    console.print(render_dashboard(state, args.width, args.height))
    with open(args.out + ".txt", "w") as f:
        f.write(console.export_text(clear=False))
    console.save_svg(args.out + ".svg", title="forage up")
    return 0


if __name__ == "__main__":
    sys.exit(main())
