"""Reading tactool MCAP files, whole or truncated.

Every file is read sequentially with mcap's :class:`StreamReader`, which needs no summary
section: a file whose writer was killed (no footer, a torn last chunk) still yields every
complete chunk before the damage. :func:`scan` reports whether the file was closed cleanly.
"""

from __future__ import annotations

import json
import logging
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Channel, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from tactool.errors import InputError, RecordingError
from tactool.io.cdr import fast_decoder
from tactool.io.writer import (
    PROVENANCE_METADATA,
    SESSION_METADATA,
    TOPIC_FEATURES,
    TOPIC_JOINTS,
    TOPIC_POSE,
    TOPIC_TAXELS,
)
from tactool.session import Experiment, FeatureSet, Session, SessionMeta, Source, TaxelEncoding

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class ScannedFile:
    """Everything read from one file. ``messages`` maps topic to (log_time ns, raw message)."""

    path: Path
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    messages: dict[str, list[Message]] = field(default_factory=lambda: defaultdict(list))
    clean: bool = False
    damage: str | None = None

    def counts(self) -> dict[str, int]:
        return {topic: len(msgs) for topic, msgs in sorted(self.messages.items())}

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """Decode the messages of ``topic`` into ROS 2 message objects, in log-time order."""
        factory = DecoderFactory()
        decoders: dict[int, Any] = {}
        out = []
        for msg in sorted(self.messages.get(topic, []), key=lambda m: (m.log_time, m.sequence)):
            decoder = decoders.get(msg.channel_id)
            if decoder is None:
                channel = self.channels[msg.channel_id]
                schema = self.schemas.get(channel.schema_id)
                decoder = None
                if schema is not None and channel.message_encoding == "cdr":
                    decoder = fast_decoder(schema.name, schema.data)
                decoder = decoder or factory.decoder_for(channel.message_encoding, schema)
                decoders[msg.channel_id] = decoder
            if decoder is None:
                raise RecordingError(f"topic {topic} is not CDR with a ros2msg schema", self.path)
            out.append((msg.log_time, decoder(msg.data)))
        return out


def scan(path: str | Path) -> ScannedFile:
    """Read every record that can be read. Raises :class:`RecordingError` if not MCAP at all."""
    path = Path(path)
    result = ScannedFile(path)
    try:
        stream = open(path, "rb")  # noqa: SIM115
    except IsADirectoryError:
        raise InputError("is a folder, expected an .mcap file", path) from None
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror}", path) from None
    with stream:
        if stream.read(len(MAGIC)) != MAGIC:
            raise RecordingError("not an MCAP file (no MCAP magic at the start)", path)
        stream.seek(0)
        seen_data_end = False
        try:
            for record in StreamReader(stream, validate_crcs=False).records:
                if isinstance(record, Header):
                    result.profile = record.profile
                elif isinstance(record, Schema):
                    result.schemas[record.id] = record
                elif isinstance(record, Channel):
                    result.channels[record.id] = record
                elif isinstance(record, Message):
                    channel = result.channels.get(record.channel_id)
                    if channel is not None:
                        result.messages[channel.topic].append(record)
                elif isinstance(record, Metadata):
                    result.metadata.setdefault(record.name, dict(record.metadata))
                elif isinstance(record, DataEnd):
                    seen_data_end = True
                elif isinstance(record, Footer):
                    result.clean = seen_data_end
        except Exception as exc:  # a torn record: keep what came before it
            result.damage = f"{type(exc).__name__}: {exc}".strip(": ")
            log.debug("%s: stopped reading at damage: %s", path, result.damage)
    if not result.clean and result.damage is None:
        result.damage = "no footer (the writer did not finish)"
    return result


def meta_from_record(path: Path, record: dict[str, str] | None) -> SessionMeta:
    if record is None:
        raise RecordingError(f"no {SESSION_METADATA} metadata: not a tactool recording", path)
    try:
        return SessionMeta(
            label=record["label"],
            experiment=Experiment(record["experiment"]),
            index=int(record.get("index", "0")),
            source=Source(record.get("source", "device")),
            seed=int(record["seed"]) if record.get("seed") else None,
            params=json.loads(record.get("params", "{}")),
            tactool_version=record.get("tactool_version", "unknown"),
        )
    except (KeyError, ValueError) as exc:
        raise RecordingError(f"bad {SESSION_METADATA} metadata: {exc}", path) from None


def _time_array(stamps: list[int]) -> np.ndarray:
    return np.asarray(stamps, dtype=np.int64)


def session_from_scan(scanned: ScannedFile) -> Session:
    path = scanned.path
    meta = meta_from_record(path, scanned.metadata.get(SESSION_METADATA))
    session = Session(meta=meta)
    joints = scanned.decoded(TOPIC_JOINTS)
    if joints:
        session.joint_names = tuple(joints[0][1].name)
        session.joint_t = _time_array([t for t, _ in joints])
        session.joint_position = np.array([m.position for _, m in joints], dtype=np.float64)
    taxels = scanned.decoded(TOPIC_TAXELS)
    if taxels:
        first = taxels[0][1]
        per_finger = int(first.taxels_per_finger)
        session.finger_names = tuple(first.finger_names)
        session.taxel_encoding = TaxelEncoding(first.encoding)
        session.taxel_t = _time_array([t for t, _ in taxels])
        values = np.array([m.values for _, m in taxels], dtype=np.float32)
        session.taxels = values.reshape(len(taxels), -1, per_finger)
        if len(first.layout):
            session.taxel_layout = np.asarray(first.layout, dtype=np.float64).reshape(per_finger, 3)
        if len(first.normals):
            session.taxel_normals = np.asarray(first.normals, dtype=np.float64).reshape(per_finger, 3)
    poses = scanned.decoded(TOPIC_POSE)
    if poses:
        session.pose_t = _time_array([t for t, _ in poses])
        session.position = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z) for _, m in poses])
        session.orientation = np.array(
            [(m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w) for _, m in poses]
        )
    return session


def features_from_scan(scanned: ScannedFile) -> FeatureSet:
    path = scanned.path
    meta = meta_from_record(path, scanned.metadata.get(SESSION_METADATA))
    rows = scanned.decoded(TOPIC_FEATURES)
    if not rows:
        raise RecordingError(f"no {TOPIC_FEATURES} messages", path)
    first = rows[0][1]
    provenance: dict[str, Any] = {}
    for key, value in scanned.metadata.get(PROVENANCE_METADATA, {}).items():
        try:
            provenance[key] = json.loads(value)
        except ValueError:
            provenance[key] = value
    return FeatureSet(
        meta=meta,
        coordinate_name=first.coordinate_name,
        coordinate=np.array([m.coordinate for _, m in rows], dtype=np.float64),
        channel_names=tuple(first.channel_names),
        values=np.array([m.values for _, m in rows], dtype=np.float64).reshape(len(rows), -1),
        provenance=provenance,
    )


def is_features(scanned: ScannedFile) -> bool:
    return TOPIC_FEATURES in scanned.messages or PROVENANCE_METADATA in scanned.metadata


def read_session(path: str | Path) -> Session:
    """Read a raw recording. Raises :class:`RecordingError` for a feature file or a non-tactool file."""
    scanned = scan(path)
    if is_features(scanned):
        raise RecordingError("is a feature file from `tactool preprocess`, expected a raw recording", path)
    return session_from_scan(scanned)


def read_features(path: str | Path) -> FeatureSet:
    """Read a feature file written by :func:`tactool.io.write_features`."""
    scanned = scan(path)
    if not is_features(scanned):
        raise RecordingError("is a raw recording, expected a feature file from `tactool preprocess`", path)
    return features_from_scan(scanned)


def read_any(path: str | Path) -> Session | FeatureSet:
    """Read either kind of tactool file."""
    scanned = scan(path)
    return features_from_scan(scanned) if is_features(scanned) else session_from_scan(scanned)


def expand_paths(paths: Iterable[str | Path]) -> list[Path]:
    """Files as given, folders searched recursively for ``*.mcap``; sorted within each folder."""
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = sorted(f for f in p.rglob("*.mcap") if f.is_file())
            if not found:
                raise InputError("folder holds no .mcap files", p)
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise InputError("no such file or folder", p)
    seen: set[Path] = set()
    unique = []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def file_info(path: str | Path) -> dict[str, Any]:
    """The `info --json` object of one file (../shared/CLI.md)."""
    scanned = scan(path)
    meta = meta_from_record(scanned.path, scanned.metadata.get(SESSION_METADATA))
    stamps = [m.log_time for msgs in scanned.messages.values() for m in msgs]
    duration = (max(stamps) - min(stamps)) / 1e9 if stamps else 0.0
    info: dict[str, Any] = {
        "file": str(path),
        "label": meta.label,
        "experiment": meta.experiment.value,
        "source": meta.source.value,
        "kind": "features" if is_features(scanned) else "recording",
        "index": meta.index,
        "duration_s": round(duration, 3),
        "messages": scanned.counts(),
        "clean": scanned.clean,
    }
    if not scanned.clean:
        info["damage"] = scanned.damage
    return info
