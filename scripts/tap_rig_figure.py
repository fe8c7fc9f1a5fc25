#!/usr/bin/env python
"""Draw docs/figures/tap-rig.png: the tap rig seen from above, where each tap lands.

    .venv/bin/pip install -e '.[figures]'      # matplotlib
    .venv/bin/python scripts/tap_rig_figure.py [--out docs/figures/tap-rig.png]

Panels: (a) the fingertip's 12 taxels and its pad in the fingertip frame; (b) backward: the
wall, its edge, and the pad centre of each of the 20 taps (plane region, then edge region),
with the fingertip drawn at the first plane tap, the first edge tap and the last edge tap;
(c) lateral: the same for the 6 + 6 taps along the edge; (d) the flat-face contact of the
pad (load probes in contact at the reference depth), which sets where the regions are. The
geometry comes from tactool.sim.tap and data/wall.json, the contact from PyBullet.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tactool.sensor import fingertip_layout  # noqa: E402
from tactool.sim import tap  # noqa: E402


def wall_xy(scenario: str, spec: tap.TapSpec, points: np.ndarray) -> np.ndarray:
    """Fingertip-frame points (N, 3) at tap ``spec``'s nominal placement, as wall-frame (u, v) mm."""
    doc = tap._scenario(scenario)
    rot = tap._finger_rotation(doc)
    u = -spec.inside_mm / 1000
    v = 0.0 if doc["scan"] == "across-edge" else spec.x_mm / 1000
    return (rot.apply(points) + [u, v, 0.0])[:, :2] * 1000


def pad_outline() -> np.ndarray:
    """The pad's footprint in the fingertip frame (m): its length along x and ±radius across."""
    pad = tap.rig()["pad"]
    r = fingertip_layout().radius
    x0, x1 = pad["base_x_m"], pad["tip_x_m"] + r
    return np.array([[x0, -r, 0], [x1, -r, 0], [x1, r, 0], [x0, r, 0], [x0, -r, 0]])


def contact(scenario: str) -> np.ndarray:
    """Probes in contact with the flat face at the reference depth, fingertip frame (J', 3) m."""
    model = tap.TapModel()
    with tap.TapSimulator(model) as sim:
        scene = sim.scene(scenario)
        z = scene.touch_height(-0.03, 0.0)
        pen = scene.penetrations(-0.03, 0.0, z - model.reference_depth_m)
    return tap._pad(fingertip_layout().radius).points[pen > 0]


def draw(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = fingertip_layout()
    fig, axes = plt.subplots(2, 2, figsize=(12, 10))
    ax = axes[0, 0]
    outline = pad_outline()
    ax.plot(outline[:, 0] * 1000, outline[:, 1] * 1000, "k-", lw=1)
    for i, (x, y, _z) in enumerate(layout.positions * 1000):
        ax.add_patch(plt.Circle((x, y), 1.6, color="tab:orange" if abs(y) < 4 else "tab:gray", alpha=0.7))
        ax.text(x, y, str(i + 1), ha="center", va="center", fontsize=9)
    ax.set_title(
        "(a) fingertip frame, from the pad side: 12 taxels\n"
        "inner (orange, ±22.5° off the pad normal), outer (grey, ±67.5°)",
        fontsize=10,
    )
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")

    for ax, scenario, title in (
        (axes[0, 1], "backward", "(b) backward: the table moves the finger towards its tip, across the edge"),
        (axes[1, 0], "lateral", "(c) lateral: the finger turned by hand; the table moves along the edge"),
    ):
        taps = tap.scenario_taps(scenario)
        centres = np.array([wall_xy(scenario, t, np.zeros((1, 3)))[0] for t in taps])
        lo, hi = centres.min(0) - 16, centres.max(0) + 16
        ax.axvspan(lo[0], 0, color="0.9")
        ax.axvline(0, color="k", lw=2)
        ax.text(0.5, hi[1] - 2, "edge", fontsize=9)
        ax.text(lo[0] + 1, hi[1] - 2, "wall (u < 0)", fontsize=9)
        ax.text(1, hi[1] - 6, "void", fontsize=9)
        for t, c in zip(taps, centres, strict=True):
            color = "tab:blue" if t.region == "plane" else "tab:red"
            ax.plot(*c, "o", color=color, ms=5)
            if t.index in ((0, 9, 10, 19) if scenario == "backward" else (0, 6)):
                ax.annotate(
                    str(t.index),
                    c,
                    textcoords="offset points",
                    xytext=(0, 6 if t.region == "plane" else -12),
                    fontsize=7,
                    ha="center",
                )
        shown = (0, 10, 19) if scenario == "backward" else (0, 6)
        for i in shown:
            t = taps[i]
            o = wall_xy(scenario, t, outline)
            ax.plot(o[:, 0], o[:, 1], "-", color="tab:blue" if t.region == "plane" else "tab:red", lw=0.8)
            for p in wall_xy(scenario, t, layout.positions):
                ax.plot(*p, ".", color="k", ms=3)
            tip = wall_xy(scenario, t, np.array([[0.012, 0, 0]]))[0]
            ax.annotate("tip", tip, fontsize=7, color="0.3")
        ax.plot([], [], "o", color="tab:blue", label="pad centre, plane taps")
        ax.plot([], [], "o", color="tab:red", label="pad centre, edge taps")
        ax.plot([], [], "-", color="k", lw=0.8, label="pad outline and taxels (taps drawn)")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, 0.93))
        ax.set_xlim(lo[0], max(hi[0], 14))
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("u, across the edge (mm)")
        ax.set_ylabel("v, along the edge (mm)")

    ax = axes[1, 1]
    for scenario, color in (("backward", "tab:green"), ("lateral", "tab:purple")):
        pts = contact(scenario)
        ax.plot(
            pts[:, 0] * 1000,
            pts[:, 1] * 1000,
            ".",
            color=color,
            ms=4,
            label=f"{scenario} mount: x {pts[:, 0].min() * 1000:.1f} to {pts[:, 0].max() * 1000:.1f} mm",
        )
    ax.plot(outline[:, 0] * 1000, outline[:, 1] * 1000, "k-", lw=1)
    ax.plot(layout.positions[:, 0] * 1000, layout.positions[:, 1] * 1000, "kx")
    ax.set_title(
        "(d) probes touching a flat face at the 1 mm reference depth\n"
        "(fingertip frame, x = taxels): backward's plane region ends\n"
        "where the edge reaches this patch",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "tap-rig.png")
    args = parser.parse_args(argv)
    draw(args.out)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
