"""``tactool view``: recordings, features and results in Rerun."""

from __future__ import annotations

from pathlib import Path

import click

from tactool.cli import cli, common_options
from tactool.cli._shared import allow_partial_option, force_option, paths_argument, progress


@cli.command()
@paths_argument
@click.option(
    "--save",
    "save",
    type=click.Path(path_type=Path),
    metavar="OUT.rrd",
    help="Write a .rrd file without any viewer (for CI, tests and sharing); open it with `rerun OUT.rrd`.",
)
@click.option("--spawn", "mode", flag_value="spawn", help="Open the native Rerun viewer (the default).")
@click.option(
    "--serve", "mode", flag_value="serve", help="Serve to a browser viewer; print its URL and wait for Ctrl-C."
)
@click.option("--web-port", type=int, default=9090, show_default=True, help="HTTP port of --serve's web viewer.")
@click.option(
    "--bind",
    default="127.0.0.1",
    show_default=True,
    metavar="ADDRESS",
    help="Address --serve listens on: loopback by default; 0.0.0.0 (or ::) serves other machines too.",
)
@click.option("--grpc-port", type=int, default=9876, show_default=True, help="gRPC port of --serve and --spawn.")
@allow_partial_option
@force_option
@common_options
@click.pass_context
def view(
    ctx: click.Context,
    paths: tuple[Path, ...],
    save: Path | None,
    mode: str | None,
    web_port: int,
    bind: str,
    grpc_port: int,
    allow_partial: bool,
    force: bool,
) -> None:
    """Look at recordings, features and results in Rerun, laid out like the papers' figures.

    PATH is a recording, a feature file from `tactool preprocess`, a folder (searched
    recursively for .mcap and .json), or the --json output of `crossval` or `margin` saved
    to a file. Tabs: one per face (joints, taxels, hand z, taxel layout, 3D scene) and per
    tap scenario; Features (face paper Figs. 5, 6, 9); one per result (Figs. 7, 8; tap paper
    Fig. 5). See docs/view.md.

    \b
    Examples:
      tactool view recordings/faces/Doll1
      tactool view recordings --save dataset.rrd && rerun dataset.rrd
      tactool crossval recordings/faces --json > crossval.json
      tactool view recordings/faces crossval.json --serve
      tactool view recordings --serve --bind 0.0.0.0   # reachable from other machines
    """
    from tactool import view as v

    if save is not None and mode is not None:
        raise click.UsageError(f"--save and --{mode} exclude each other")
    target = v.ViewTarget(save, mode, bind, grpc_port, web_port, force)
    with progress(ctx, v.count_inputs(paths), "reading") as advance:
        shown = v.show(paths, target, advance=advance, allow_partial=allow_partial)
    if shown.server is None:
        click.echo(shown.summary())
        return
    code = v.serve_until_stopped(shown.server, announce=lambda: _announce(shown.summary()))
    if code is not None:
        raise click.ClickException(f"the Rerun web server stopped (exit code {code})")


def _announce(summary: str) -> None:
    click.echo(summary)
    click.echo("press Ctrl-C to stop", err=True)
