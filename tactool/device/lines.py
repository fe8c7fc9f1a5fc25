"""The device line formats (docs/device.md): one frame per line, as JSON objects or CSV rows.

Parsing turns a line into a :class:`DeviceSample`: the frame's streams plus the device's own
timestamp (seconds, any origin) if it sent one; the recorder stamps it onto the wall clock.
Formatting is the inverse, used by the emulator: ``parse(format(frame)) == frame``.

Names (joints, fingers) and the taxel encoding may be sent once and are remembered in a
:class:`StreamNames`; a line that changes them, or sends values that do not fit them, is
malformed (:class:`MalformedLine`) and the recorder skips it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from tactool.session import Frame, Session, TaxelEncoding


class LineFormat(str, Enum):
    JSONL = "jsonl"
    CSV = "csv"


class MalformedLine(ValueError):
    """A line that is not a frame; the message says why. The recorder counts and skips it."""


@dataclass(frozen=True)
class SessionEnd:
    """The end-of-session line: the device says the session is complete.

    JSON lines: ``{"end": true, "frames": N}``; CSV: ``end,N``. ``frames`` (optional) is how many
    frame lines the device sent, so the recorder can tell whether any were lost on the way.
    """

    frames: int | None = None


def format_end_line(fmt: LineFormat, frames: int | None) -> str:
    """The end-of-session line, newline included; the inverse of :func:`parse_end_line`."""
    if LineFormat(fmt) is LineFormat.CSV:
        return "end\n" if frames is None else f"end,{frames}\n"
    doc: dict[str, Any] = {"end": True} if frames is None else {"end": True, "frames": frames}
    return json.dumps(doc, separators=(",", ":")) + "\n"


def parse_end_line(line: str, fmt: LineFormat) -> SessionEnd | None:
    """A :class:`SessionEnd` if ``line`` is the end-of-session line, else None."""
    text = line.strip()
    if LineFormat(fmt) is LineFormat.CSV:
        cells = [c.strip() for c in text.split(",")]
        if cells[0] != "end" or len(cells) > 2:
            return None
        return SessionEnd(int(cells[1]) if len(cells) == 2 and cells[1].isdigit() else None)
    if not text.startswith("{") or '"end"' not in text:
        return None
    try:
        doc = json.loads(text)
    except ValueError:
        return None
    if not isinstance(doc, dict) or doc.get("end") is not True:
        return None
    frames = doc.get("frames")
    return SessionEnd(frames if isinstance(frames, int) and not isinstance(frames, bool) and frames >= 0 else None)


@dataclass
class StreamNames:
    """What a session's lines have said once and must keep saying.

    ``joint_names`` (J,), ``finger_names`` (F,), ``taxels_per_finger`` P and ``encoding`` are
    None until the device first sends them; afterwards a different value is refused.
    """

    joint_names: tuple[str, ...] | None = None
    finger_names: tuple[str, ...] | None = None
    taxels_per_finger: int | None = None
    encoding: TaxelEncoding | None = None

    def learn(self, attr: str, value: Any) -> None:
        known = getattr(self, attr)
        if known is None:
            setattr(self, attr, value)
        elif known != value:
            raise MalformedLine(f"{attr} changed from {_show(known)} to {_show(value)}")


@dataclass
class DeviceSample:
    """One parsed line. ``t_s`` is the device's clock in seconds, or None (use receive time).

    Shapes and units as in :class:`tactool.session.Frame`: ``joint_position`` (J,) rad,
    ``taxels`` (F, P) raw units, ``position`` (3,) metres, ``orientation`` (4,) xyzw.
    """

    t_s: float | None
    joint_position: np.ndarray | None = None
    taxels: np.ndarray | None = None
    position: np.ndarray | None = None
    orientation: np.ndarray | None = None

    def to_frame(self, t_ns: int) -> Frame:
        return Frame(t_ns, self.joint_position, self.taxels, self.position, self.orientation)


def _show(value: Any) -> str:
    if isinstance(value, Enum):
        return str(value.value)
    return json.dumps(list(value)) if isinstance(value, tuple) else str(value)


def _number(value: Any, what: str) -> float:
    # bool is an int in Python; a device sending true/false has a bug worth reporting
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MalformedLine(f"{what} is not a number: {json.dumps(value)[:40]}")
    out = float(value)
    if not math.isfinite(out):
        raise MalformedLine(f"{what} is not finite: {value}")
    return out


def _vector(value: Any, what: str, length: int | None = None) -> np.ndarray:
    if not isinstance(value, list):
        raise MalformedLine(f"{what} is not a list")
    if length is not None and len(value) != length:
        raise MalformedLine(f"{what} has {len(value)} values, expected {length}")
    return np.array([_number(v, what) for v in value], dtype=np.float64)


def _names(value: Any, what: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise MalformedLine(f"{what} is not a list of names")
    if len(set(value)) != len(value):
        raise MalformedLine(f"{what} repeats a name")
    return tuple(value)


def _default_fingers(count: int) -> tuple[str, ...]:
    return tuple(f"finger{i}" for i in range(count))


def _taxels(rows: np.ndarray, names: StreamNames, fingers: tuple[str, ...] | None) -> np.ndarray:
    """Check a (F, P) taxel array against the names known so far, learning what is new."""
    if fingers is not None:
        if len(fingers) != rows.shape[0]:
            raise MalformedLine(f"fingers has {len(fingers)} names, taxels has {rows.shape[0]} rows")
        names.learn("finger_names", fingers)
    elif names.finger_names is None:
        names.learn("finger_names", _default_fingers(rows.shape[0]))
    elif len(names.finger_names) != rows.shape[0]:
        raise MalformedLine(f"taxels has {rows.shape[0]} rows, expected {len(names.finger_names)} fingers")
    names.learn("taxels_per_finger", int(rows.shape[1]))
    return rows.astype(np.float32)


# ---------------------------------------------------------------------------------------------
# JSON lines


def parse_jsonl_line(line: str, names: StreamNames) -> DeviceSample:
    """Parse one JSON-lines frame (docs/device.md), learning names into ``names``.

    Raises :class:`MalformedLine` for anything that is not a frame.
    """
    try:
        doc = json.loads(line)
    except ValueError as exc:
        raise MalformedLine(f"not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise MalformedLine("not a JSON object")
    t_s = None if doc.get("t") is None else _number(doc["t"], "t")
    if "encoding" in doc:
        try:
            names.learn("encoding", TaxelEncoding(doc["encoding"]))
        except ValueError:
            choices = ", ".join(e.value for e in TaxelEncoding)
            raise MalformedLine(f"encoding {doc['encoding']!r} is not one of {choices}") from None
    sample = DeviceSample(t_s)

    if "joints" in doc:
        joints = doc["joints"]
        if not isinstance(joints, dict) or not joints:
            raise MalformedLine('joints is not an object {"name": rad, ...}')
        joint_names = _names(list(joints), "joints")
        names.learn("joint_names", joint_names)
        sample.joint_position = np.array([_number(joints[n], f"joint {n}") for n in joint_names])
    elif "joint_position" in doc:
        if "joint_names" in doc:
            names.learn("joint_names", _names(doc["joint_names"], "joint_names"))
        if names.joint_names is None:
            raise MalformedLine("joint_position before any joint_names")
        sample.joint_position = _vector(doc["joint_position"], "joint_position", len(names.joint_names))

    if "taxels" in doc:
        raw = doc["taxels"]
        if isinstance(raw, list) and raw and not isinstance(raw[0], list):
            raw = [raw]  # a flat list: one fingertip
        if not isinstance(raw, list) or not raw:
            raise MalformedLine("taxels is not a list of rows")
        width = len(raw[0]) if isinstance(raw[0], list) else 0
        if width == 0:
            raise MalformedLine("taxels has an empty row")
        rows = np.stack([_vector(r, "taxels", width) for r in raw])
        fingers = _names(doc["fingers"], "fingers") if "fingers" in doc else None
        sample.taxels = _taxels(rows, names, fingers)

    if "position" in doc:
        sample.position = _vector(doc["position"], "position", 3)
    elif "z" in doc:
        sample.position = np.array([0.0, 0.0, _number(doc["z"], "z")])
    if "orientation" in doc:
        if sample.position is None:
            raise MalformedLine("orientation without position")
        sample.orientation = _vector(doc["orientation"], "orientation", 4)

    if sample.joint_position is None and sample.taxels is None and sample.position is None:
        raise MalformedLine("no joints, taxels or position in the line")
    return sample


def _floats(values: np.ndarray) -> list[float]:
    # repr of a Python float reads back exactly; float32 taxels widen to float64 losslessly
    return [float(v) for v in np.asarray(values).ravel()]


def format_jsonl_line(
    frame: Frame,
    joint_names: Sequence[str],
    finger_names: Sequence[str],
    t_s: float | None,
    encoding: TaxelEncoding | None = None,
) -> str:
    """One JSON-lines frame for ``frame``, without the newline; the inverse of :func:`parse_jsonl_line`."""
    doc: dict[str, Any] = {} if t_s is None else {"t": t_s}
    if frame.joint_position is not None:
        doc["joints"] = dict(zip(joint_names, _floats(frame.joint_position), strict=True))
    if frame.taxels is not None:
        taxels = np.asarray(frame.taxels)
        doc["fingers"] = list(finger_names)
        doc["taxels"] = [_floats(row) for row in taxels]
        if encoding is not None:
            doc["encoding"] = encoding.value
    if frame.position is not None:
        doc["position"] = _floats(frame.position)
        if frame.orientation is not None:
            doc["orientation"] = _floats(frame.orientation)
    return json.dumps(doc, separators=(",", ":"))


# ---------------------------------------------------------------------------------------------
# CSV

#: A taxel column: finger name, "_t", taxel number counted from 1 (``index_t01``).
TAXEL_COLUMN = re.compile(r"^(?P<finger>.+)_t(?P<k>\d+)$")
POSITION_COLUMNS = ("x", "y", "z")
ORIENTATION_COLUMNS = ("qx", "qy", "qz", "qw")


@dataclass
class CsvColumns:
    """Where each stream sits in a CSV row (column indices)."""

    header: tuple[str, ...]
    t: int | None = None
    joints: list[int] = field(default_factory=list)
    taxels: list[list[int]] = field(default_factory=list)  # (F, P) column indices
    position: list[int] = field(default_factory=list)  # 3 columns, or 1 (z only)
    orientation: list[int] = field(default_factory=list)

    @classmethod
    def from_header(cls, header: tuple[str, ...], names: StreamNames) -> CsvColumns:
        if len(set(header)) != len(header):
            raise MalformedLine("header repeats a column name")
        cols = cls(header)
        joint_names: list[str] = []
        fingers: dict[str, dict[int, int]] = {}
        for i, name in enumerate(header):
            taxel = TAXEL_COLUMN.match(name)
            if name == "t":
                cols.t = i
            elif name in POSITION_COLUMNS or name in ORIENTATION_COLUMNS:
                continue
            elif taxel:
                fingers.setdefault(taxel["finger"], {})[int(taxel["k"])] = i
            else:
                joint_names.append(name)
                cols.joints.append(i)
        index = {name: i for i, name in enumerate(header)}
        if all(c in index for c in POSITION_COLUMNS):
            cols.position = [index[c] for c in POSITION_COLUMNS]
        elif "z" in index and "x" not in index and "y" not in index:
            cols.position = [index["z"]]
        elif any(c in index for c in POSITION_COLUMNS):
            raise MalformedLine("position needs columns x,y,z (or z alone)")
        if any(c in index for c in ORIENTATION_COLUMNS):
            if not all(c in index for c in ORIENTATION_COLUMNS) or not cols.position:
                raise MalformedLine("orientation needs columns qx,qy,qz,qw and a position")
            cols.orientation = [index[c] for c in ORIENTATION_COLUMNS]
        if fingers:
            counts = {len(ks) for ks in fingers.values()}
            per_finger = counts.pop()
            if counts or any(sorted(ks) != list(range(1, per_finger + 1)) for ks in fingers.values()):
                raise MalformedLine("taxel columns must be FINGER_t01..FINGER_tP, the same P for every finger")
            names.learn("finger_names", tuple(fingers))
            names.learn("taxels_per_finger", per_finger)
            cols.taxels = [[ks[k] for k in range(1, per_finger + 1)] for ks in fingers.values()]
        if joint_names:
            names.learn("joint_names", tuple(joint_names))
        if not (cols.joints or cols.taxels or cols.position):
            raise MalformedLine("header names no joint, taxel or position column")
        return cols


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class CsvParser:
    """Parses CSV lines: the first header line names the columns, every other line is a row.

    A header may be repeated (a device that restarts sends it again) but not changed. In a
    row, a stream whose cells are all empty is absent from that frame.
    """

    def __init__(self, names: StreamNames) -> None:
        self.names = names
        self.columns: CsvColumns | None = None

    def parse(self, line: str) -> DeviceSample | None:
        """A sample for a row, None for a header line; :class:`MalformedLine` otherwise."""
        cells = tuple(c.strip() for c in line.split(","))
        if all(cells) and not _is_number(cells[0]):
            if self.columns is None:
                self.columns = CsvColumns.from_header(cells, self.names)
            elif cells != self.columns.header:
                raise MalformedLine("a header different from the first one")
            return None
        if self.columns is None:
            raise MalformedLine("a row before the header line")
        cols = self.columns
        if len(cells) != len(cols.header):
            raise MalformedLine(f"{len(cells)} cells, the header has {len(cols.header)} columns")
        sample = DeviceSample(None if cols.t is None or not cells[cols.t] else self._cell(cells, cols.t))
        sample.joint_position = self._group(cells, cols.joints)
        if cols.taxels:
            flat = self._group(cells, [i for row in cols.taxels for i in row])
            if flat is not None:
                sample.taxels = flat.reshape(len(cols.taxels), -1).astype(np.float32)
        position = self._group(cells, cols.position)
        if position is not None:
            sample.position = position if len(position) == 3 else np.array([0.0, 0.0, position[0]])
            sample.orientation = self._group(cells, cols.orientation)
        if sample.joint_position is None and sample.taxels is None and sample.position is None:
            raise MalformedLine("a row with no values")
        return sample

    def _header(self) -> tuple[str, ...]:
        if self.columns is None:  # rows are parsed only after the header (see parse)
            raise MalformedLine("a row before the header")
        return self.columns.header

    def _cell(self, cells: tuple[str, ...], i: int) -> float:
        try:
            value = float(cells[i])
        except ValueError:
            raise MalformedLine(f"column {self._header()[i]} is not a number: {cells[i][:40]!r}") from None
        if not math.isfinite(value):
            raise MalformedLine(f"column {self._header()[i]} is not finite: {cells[i]}")
        return value

    def _group(self, cells: tuple[str, ...], idx: list[int]) -> np.ndarray | None:
        if not idx or not any(cells[i] for i in idx):
            return None
        missing = [self._header()[i] for i in idx if not cells[i]]
        if missing:
            raise MalformedLine(f"empty cells in a stream that has values: {', '.join(missing[:3])}")
        return np.array([self._cell(cells, i) for i in idx])


class JsonlParser:
    """The JSON-lines counterpart of :class:`CsvParser`."""

    def __init__(self, names: StreamNames) -> None:
        self.names = names

    def parse(self, line: str) -> DeviceSample | None:
        return parse_jsonl_line(line, self.names)


def make_parser(fmt: LineFormat, names: StreamNames) -> CsvParser | JsonlParser:
    return CsvParser(names) if LineFormat(fmt) is LineFormat.CSV else JsonlParser(names)


def csv_header(
    joint_names: Sequence[str], finger_names: Sequence[str], taxels_per_finger: int, pose: bool, orientation: bool
) -> str:
    """The CSV header line for these streams (without the newline)."""
    cols = ["t", *joint_names]
    cols += [f"{f}_t{k:02d}" for f in finger_names for k in range(1, taxels_per_finger + 1)]
    if pose:
        cols += list(POSITION_COLUMNS)
        if orientation:
            cols += list(ORIENTATION_COLUMNS)
    return ",".join(cols)


def format_csv_row(frame: Frame, n_joints: int, n_taxels: int, pose: bool, orientation: bool, t_s: float | None) -> str:
    """One CSV row for ``frame``: empty cells for the streams it lacks; the inverse of :class:`CsvParser`."""

    def cells(values: np.ndarray | None, count: int) -> list[str]:
        return [""] * count if values is None else [repr(v) for v in _floats(values)]

    row = ["" if t_s is None else repr(float(t_s))]
    row += cells(frame.joint_position, n_joints)
    row += cells(frame.taxels, n_taxels)
    if pose:
        row += cells(frame.position, 3)
        if orientation:
            row += cells(None if frame.position is None else frame.orientation, 4)
    return ",".join(row)


def session_lines(session: Session, fmt: LineFormat) -> Iterator[tuple[int, str]]:
    """Every frame of ``session`` as ``(t_ns, line)`` in the device format, newline included.

    CSV starts with its header line (stamped with the first frame's time). ``t`` counts
    seconds from the session's first frame, as a device clock would.
    """
    from tactool.io.writer import session_frames  # io owns the merge of streams into frames

    frames = list(session_frames(session))
    if not frames:
        return
    t0 = frames[0].t_ns
    joints, fingers = tuple(session.joint_names), tuple(session.finger_names)
    if LineFormat(fmt) is LineFormat.CSV:
        per_finger = int(session.taxels.shape[-1]) if len(session.taxel_t) else 0
        pose = bool(len(session.pose_t))
        orientation = pose and len(session.orientation) == len(session.pose_t)
        yield t0, csv_header(joints, fingers if per_finger else (), per_finger, pose, orientation) + "\n"
        n_taxels = len(fingers) * per_finger
        for frame in frames:
            row = format_csv_row(frame, len(joints), n_taxels, pose, orientation, (frame.t_ns - t0) / 1e9)
            yield frame.t_ns, row + "\n"
        return
    encoding: TaxelEncoding | None = session.taxel_encoding
    for frame in frames:
        said = encoding if frame.taxels is not None else None
        line = format_jsonl_line(frame, joints, fingers, (frame.t_ns - t0) / 1e9, said)
        if frame.taxels is not None:
            encoding = None  # said once is enough
        yield frame.t_ns, line + "\n"
