"""The one exception family of tactool.

The library raises these; only the CLI turns them into exit codes and one-line messages.
"""

from __future__ import annotations

from pathlib import Path


class TactoolError(Exception):
    """Base of every error tactool raises on purpose. Exit code 2: bad usage or bad input."""

    exit_code = 2

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = None if path is None else str(path)
        self.problem = message
        super().__init__(f"{self.path}: {message}" if self.path else message)


class InputError(TactoolError):
    """An input file or value that tactool cannot use (names the file and the problem)."""


class RecordingError(InputError):
    """A recording that cannot be read: not MCAP, truncated beyond use, or missing topics."""


class FeatureError(InputError):
    """A session that cannot be preprocessed: too short, non-finite, or z that does not move."""


class ModelError(InputError):
    """A model file that fails validation, or a model used before it was fitted."""


class OutputError(TactoolError):
    """An output that cannot be written, or exists already without --force."""


class DeviceError(TactoolError):
    """A device that cannot be opened or sends frames that cannot be parsed."""


class DeviceDisconnected(DeviceError):
    """The device went away before the session ended. Exit code 3; what arrived is kept."""

    exit_code = 3


class PartialSessionError(RecordingError):
    """A session that was not closed cleanly, or stops short of its recorded extent.

    Analysis refuses it unless told otherwise (``--allow-partial``, ``allow_partial=True``):
    features of part of a scan, resampled onto the full grid, no longer mean what a whole
    scan's do.
    """


class BatchError(InputError):
    """Several inputs of one batch are bad. ``errors`` holds one :class:`TactoolError` per bad file."""

    def __init__(self, errors: list[TactoolError], total: int) -> None:
        self.errors = list(errors)
        self.total = total
        super().__init__(f"{len(self.errors)} of {total} inputs are bad (--skip-invalid goes on without them)")
