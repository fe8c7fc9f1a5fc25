"""`tactool record sim-face`: simulated face scans (face paper, Sec. II); see tactool/cli/record.py."""

from __future__ import annotations

from pathlib import Path

import click

from tactool.cli._shared import positive, progress, simulation_outputs
from tactool.cli.record import record
from tactool.sim.faces import FACE_NAMES  # numpy only: PyBullet is imported when recording


@record.command("sim-face")
@click.option("--face", required=True, type=click.Choice(FACE_NAMES), help="Which face the iCub hand scans.")
@click.option(
    "--trajectories",
    type=int,
    default=10,
    show_default=True,
    callback=positive,
    help="Scans, shifted horizontally to span the face's width.",
)
@simulation_outputs("Folder for the recordings, one <Face>_<NN>.mcap per trajectory.")
@click.pass_context
def sim_face(ctx: click.Context, face: str, trajectories: int, seed: int, out: Path, force: bool) -> None:
    """Simulate the iCub hand scanning a face with its index and middle fingers.

    PyBullet moves the hand from the forehead to below the chin while a PD pressure loop
    on the fingertip taxels keeps both fingers on the face. Each trajectory becomes one
    MCAP file with the finger angles, taxels and hand position at 50 Hz. The same --seed
    gives byte-identical files.

    \b
    Examples:
      tactool record sim-face --face Doll1 --out recordings/faces/Doll1
      tactool record sim-face --face HOAP --trajectories 3 --seed 7 --out /tmp/hoap --force
    """
    from tactool.sim.face_scan import record_faces

    with progress(ctx, trajectories, f"{face}") as advance:
        paths = record_faces(face, out, trajectories=trajectories, seed=seed, force=force, advance=advance)
    click.echo(f"{len(paths)} {face} scans written to {out}")
