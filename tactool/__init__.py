"""tactool: record touch sessions to MCAP and classify them (face scans, fingertip taps)."""

__version__ = "0.1.0"
