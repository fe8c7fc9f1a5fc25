"""`tactool record device`: record a real device (serial port or socket) to MCAP."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from tactool.cli import common_options
from tactool.cli._shared import force_option, line_format_option, positive, status_line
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
@line_format_option("Line format the device sends (docs/device.md).")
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
def record_device(ctx: click.Context, /, url: str, **options: Any) -> None:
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
    from tactool.device import progress_text, stop_on_signals
    from tactool.device import record_device as run

    with status_line(ctx) as status, stop_on_signals() as stop:
        shown = None if status is None else lambda *state: status(progress_text(url, *state))
        report = run(url, stop=stop, progress=shown, **options)
    click.echo(report.summary())
