#!/usr/bin/env python3
"""Record a sweep of taps *across* the wall's edge, for the localisation experiment.

The sample scenarios scan *along* the edge (backward, lateral), so a tap's position along the
scan barely changes what the taxels feel (only through the wall's 0.8-1.5° yaw). This sweep
uses the backward mount (finger axis along the edge) but steps the pad centre across the
edge: ``inside_mm`` = +5, +4, ..., -5 mm (5 mm inside the wall to 5 mm beyond the edge), at
one table position. The simulator is tactool.sim.tap, unchanged: the sweep is one more
scenario added, in this process only, to the rig description it reads (data/wall.json).

    python scripts/tap_across_edge.py --seed 0 --out /tmp/taps-across/seed0
    python scripts/tap_across_edge.py --seed 1 --out /tmp/taps-across/seed1
    python scripts/tap_localise.py /tmp/taps-across/seed0 /tmp/taps-across/seed1 --key inside_mm
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

from tactool.errors import TactoolError
from tactool.sim import tap

SCENARIO = "across-edge"
INSIDE_MM = [float(v) for v in range(5, -6, -1)]  # +5 .. -5 mm, 1 mm apart


def add_scenario() -> None:
    """The backward mount, one tap per pad-centre distance from the edge, all labelled edge."""
    doc = copy.deepcopy(tap.rig()["scenarios"]["backward"])
    doc["description"] = "backward mount; the pad centre steps across the edge, +5 mm inside to 5 mm beyond"
    doc["taps"] = [{"region": "edge", "x_mm": [0.0], "inside_mm": v} for v in INSIDE_MM]
    tap.rig()["scenarios"][SCENARIO] = doc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)
    add_scenario()
    try:
        paths = tap.record_taps(SCENARIO, args.out, seed=args.seed, force=args.force)
    except TactoolError as exc:
        print(f"tap_across_edge: error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.out}: {len(paths)} taps across the edge (inside_mm {INSIDE_MM[0]:+g} .. {INSIDE_MM[-1]:+g}, seed {args.seed})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
