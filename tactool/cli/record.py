"""`tactool record ...`: sessions from the simulations and from real devices."""

from __future__ import annotations

from tactool.cli import cli, common_options


@cli.group()
@common_options
def record() -> None:
    """Record sessions to MCAP: simulated face scans and taps, or a real device.

    \b
    Examples:
      tactool record sim-face --face Doll1 --out recordings/faces/Doll1
      tactool record sim-tap --scenario backward --out recordings/taps/backward
      tactool record device --port socket://localhost:7000 --label Doll1 --out s.mcap
    """


# Each `record` subcommand lives in its own module.
from tactool.cli import record_device, record_sim_face, record_sim_tap  # noqa: E402,F401
