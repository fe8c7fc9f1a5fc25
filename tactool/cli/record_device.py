"""`tactool record device`: record a real device (serial port or socket) to MCAP."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from tactool.cli import common_options
from tactool.cli._shared import force_option, positive, show_progress
from tactool.cli.record import record
from tactool.session import Experiment, TaxelEncoding


@record.command("device")
@click.option(
    "--port",
    "url",
    required=True,
    metavar="URL",
    help="pyserial URL or device path: /dev/ttyUSB0, socket://HOST:PORT, rfc2217://..., loop://.",
)
@click.option("--label", required=True, help="The session's label: the face, or the class of a tap.")
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["jsonl", "csv"]),
    default="jsonl",
    show_default=True,
    help="Line format the device sends (docs/device.md).",
)
@click.option(
    "--duration",
    type=float,
    default=None,
    callback=positive,
    metavar="S",
    help="Stop after S seconds, counted from the first frame. Default: until Ctrl-C or SIGTERM.",
)
@click.option(
    "--baud",
    type=int,
    default=115200,
    show_default=True,
    callback=positive,
    help="Baud rate of a serial port (ignored by sockets).",
)
@click.option(
    "--experiment",
    type=click.Choice([e.value for e in Experiment]),
    default="face-scan",
    show_default=True,
    help="Which experiment the session belongs to.",
)
@click.option(
    "--index", type=click.IntRange(min=0), default=0, show_default=True, help="Trajectory or tap index of the session."
)
@click.option(
    "--encoding",
    type=click.Choice([e.value for e in TaxelEncoding]),
    default=None,
    help="Taxel encoding if the device does not send one. Default: by --experiment.",
)
@click.option(
    "--out",
    required=True,
    type=click.Path(path_type=Path),
    metavar="FILE",
    help="The .mcap file to write (FILE.part while recording).",
)
@force_option
@common_options
@click.pass_context
def record_device(
    ctx: click.Context,
    url: str,
    label: str,
    fmt: str,
    duration: float | None,
    baud: int,
    experiment: str,
    index: int,
    encoding: str | None,
    out: Path,
    force: bool,
) -> None:
    """Record frames streamed by a device, one per line, into an MCAP session file.

    Frames are written as they arrive and flushed every second: a killed recorder leaves
    FILE.part, which `tactool info` reads and `tactool recover` mends. Ctrl-C, SIGTERM or
    --duration end the recording cleanly (exit 0). A device that disconnects earlier ends
    it with exit 3, keeping what arrived. Malformed lines are skipped and counted.

    \b
    Examples:
      tactool record device --port /dev/ttyUSB0 --label Doll1 --duration 10 --out doll1.mcap
      tactool record device --port socket://localhost:7000 --format csv --label edge \\
          --experiment tap --out tap00.mcap
    """
    from tactool.device import record_device as run
    from tactool.device import stop_on_signals

    tty = show_progress(ctx)

    def progress(frames: int, rate: float, malformed: int) -> None:
        skipped = f", {malformed} malformed" if malformed else ""
        click.echo(f"\r{url}: {frames} frames, {rate:.1f} Hz{skipped}   ", file=sys.stderr, nl=False)

    try:
        with stop_on_signals() as stop:
            report = run(
                url,
                out,
                label,
                fmt,
                duration,
                baud=baud,
                experiment=experiment,
                index=index,
                encoding=encoding,
                force=force,
                stop=stop,
                progress=progress if tty else None,
            )
    finally:
        if tty:
            click.echo(file=sys.stderr)
    skipped = f", {report.malformed} malformed lines skipped" if report.malformed else ""
    click.echo(
        f"{report.path}: {report.frames} frames in {report.seconds:.1f} s ({report.rate_hz:.1f} Hz) "
        f"from {url}, ended by {report.ending.value}{skipped}"
    )
