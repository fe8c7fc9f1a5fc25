"""Commands about files: info and recover (preprocess and export live in analysis)."""

from __future__ import annotations

from pathlib import Path

import click

from tactool.cli import cli, common_options
from tactool.cli._shared import (
    batch_policy,
    emit_json,
    force_option,
    json_option,
    paths_argument,
    skip_invalid_option,
)


@cli.command()
@paths_argument
@skip_invalid_option
@json_option
@common_options
def info(paths: tuple[Path, ...], skip_invalid: bool, as_json: bool) -> None:
    """Show label, experiment, source, duration and message counts of recordings.

    PATH is an .mcap file or a folder, searched recursively. A file not closed cleanly
    (its writer was killed) shows clean = no; `tactool recover` mends it. A partial session
    (not closed cleanly, recovered, or short of its recorded extent) shows partial = yes and
    why; the analysis commands refuse it without --allow-partial. Files that cannot be read
    are each named (exit 2); with --skip-invalid the others are shown.

    \b
    Examples:
      tactool info recordings/faces
      tactool info recordings/taps/backward/tap00.mcap --json
    """
    from tactool.io import expand_paths
    from tactool.io.batch import describe_batch, format_info, info_document

    rows, report = describe_batch(expand_paths(paths), batch_policy(skip_invalid=skip_invalid))
    if as_json:
        emit_json(info_document(rows, report))
        return
    click.echo(format_info(rows))


@cli.command()
@click.argument("source", type=click.Path(path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(path_type=Path), help="Where to write the mended file.")
@force_option
@common_options
def recover(source: Path, out: Path, force: bool) -> None:
    """Mend a recording whose writer was killed, keeping every complete message.

    The input is left as it is. Recordings in progress are named NAME.mcap.part; after a
    crash, that file is what to recover.

    \b
    Examples:
      tactool recover session.mcap.part --out session.mcap
    """
    from tactool.io.recover import recover as do_recover

    report = do_recover(source, out, force=force)
    total = sum(report.messages.values())
    state = "was already clean" if report.was_clean else f"damage: {report.damage}"
    click.echo(f"{report.out}: {total} messages recovered from {report.source} ({state})")
