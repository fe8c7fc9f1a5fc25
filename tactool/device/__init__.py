"""Real devices: the line formats, the recorder loop over pyserial URLs, and a TCP emulator."""

from tactool.device.emulator import DeviceEmulator, EmulatorReport, serve_session
from tactool.device.lines import (
    CsvParser,
    DeviceSample,
    JsonlParser,
    LineFormat,
    MalformedLine,
    SessionEnd,
    StreamNames,
    csv_header,
    format_csv_row,
    format_end_line,
    format_jsonl_line,
    make_parser,
    parse_end_line,
    parse_jsonl_line,
    session_lines,
)
from tactool.device.source import DeviceClock, Ending, RecordReport, progress_text, record_device, stop_on_signals

__all__ = [
    "CsvParser",
    "DeviceClock",
    "DeviceEmulator",
    "DeviceSample",
    "EmulatorReport",
    "Ending",
    "JsonlParser",
    "LineFormat",
    "MalformedLine",
    "RecordReport",
    "SessionEnd",
    "StreamNames",
    "csv_header",
    "format_csv_row",
    "format_end_line",
    "format_jsonl_line",
    "make_parser",
    "parse_end_line",
    "parse_jsonl_line",
    "progress_text",
    "record_device",
    "serve_session",
    "session_lines",
    "stop_on_signals",
]
