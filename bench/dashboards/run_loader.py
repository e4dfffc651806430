"""One recording opened for a dashboard: its topics by column, its vehicle, and its two clocks.

Sample times come from each message's own ``timestamp``, not from the order of reading. Two
kinds of stamp occur: the epoch clock (the host's wall clock, or the lockstep sim's start plus
its simulated time) and a device's own clock counted from its zero (the thrust stand's). On the
``sample_time`` timeline an epoch stamp counts from the run's first epoch stamp, a device stamp
from the device's zero; both then move by the run's alignment shift (``--align``). A topic whose
stamps were never set (all zero) takes its log times instead, with a note.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar, cast

import numpy as np
from google.protobuf.message import Message

from bench.dashboards.columns import IntArray, Times
from bench.devices.vehicle.params_file import parse_params
from bench.errors import ParamError, SpecError
from bench.model.vehicle import VehicleSpec
from bench.telemetry.metadata import PARAMS_MEDIA_TYPE
from bench.telemetry.reader import TopicMessages, open_recording
from bench.vehicles import load_vehicle, parse_vehicle

M = TypeVar("M", bound=Message)
#: stamps at or after this (1973) are on the epoch clock; smaller ones count from a device's zero
EPOCH_CLOCK_MIN_NS = 100_000_000 * 1_000_000_000


@dataclass
class Run:
    """A recording's topics, read whole, with what a dashboard needs to draw them."""

    path: Path
    #: the name that tags this run's series (the file name without .mcap)
    label: str
    topics: dict[str, TopicMessages]
    vehicle: VehicleSpec
    #: gamma of P = gamma f^1.5 (eq 3): the calibration the run was recorded with, else the vehicle's
    gamma_w_per_n1_5: float
    #: the recording's metadata records
    metadata: dict[str, dict[str, str]]
    #: the firmware parameters attached to the recording (name -> value; empty without a .params file)
    params: dict[str, float]
    #: what was assumed or left out while reading, one sentence each
    notes: list[str] = field(default_factory=list)
    #: sample times are shifted by this much (the alignment event's sample time), ns
    shift_ns: int = 0
    #: a batch of a recording still being made (``bench trial --live``): a topic it lacks may come
    #: later, so the converters draw no stand-in for it
    live: bool = False
    #: live: the topics of this batch and of the batches before it
    seen_topics: frozenset[str] = frozenset()
    _stamps: dict[str, IntArray] = field(default_factory=dict, repr=False)
    _zero_ns: int | None = field(default=None, repr=False)

    def has(self, topic: str) -> bool:
        return topic in self.topics

    def messages(self, topic: str, message_type: type[M]) -> list[M]:
        """The topic's messages in log-time order (empty if the recording has none), typed as the
        catalogue's ``message_type`` of the topic. (A recording made with an older contract decodes
        to a class built from its own schema: another class, with the fields of its time.)"""
        found = self.topics.get(topic)
        return cast(list[M], found.messages) if found is not None else []

    def stamps_ns(self, topic: str) -> IntArray:
        """Each message's own timestamp, ns (its log time when the topic's stamps are unset)."""
        stamps = self._stamps.get(topic)
        if stamps is None:
            found = self.topics.get(topic)
            stamps = _timestamps_ns(found.messages if found is not None else [])
            if len(stamps) and not stamps.any():
                self.notes.append(f"{topic} carries no timestamps: its sample times are its log times")
                stamps = np.asarray(self.topics[topic].log_time_ns, dtype=np.int64)
            self._stamps[topic] = stamps
        return stamps

    @property
    def zero_ns(self) -> int:
        """The run's first stamp on the epoch clock (0 if no topic uses the epoch clock)."""
        if self._zero_ns is None:
            firsts = [
                int(s.min()) for t in self.topics if len(s := self.stamps_ns(t)) and s.min() >= EPOCH_CLOCK_MIN_NS
            ]
            self._zero_ns = min(firsts, default=0)
        return self._zero_ns

    def sample_time_ns(self, stamps_ns: IntArray) -> IntArray:
        """Stamps as ``sample_time``: from the run's zero (epoch clock) or the device's, minus the shift."""
        on_epoch = stamps_ns >= EPOCH_CLOCK_MIN_NS
        out: IntArray = np.where(on_epoch, stamps_ns - self.zero_ns, stamps_ns) - self.shift_ns
        return out

    def sample_time_ns_of(self, stamp_ns: int) -> int:
        """One stamp as ``sample_time``."""
        return int(self.sample_time_ns(np.array([stamp_ns], dtype=np.int64))[0])

    def times(self, topic: str) -> Times:
        """Both timelines of the topic's messages."""
        log = np.asarray(self.topics[topic].log_time_ns, dtype=np.int64) if self.has(topic) else _EMPTY
        return Times(log, self.sample_time_ns(self.stamps_ns(topic)))


_EMPTY: IntArray = np.zeros(0, dtype=np.int64)


def _timestamps_ns(msgs: list[Message]) -> IntArray:
    stamps = [m.timestamp for m in msgs]  # type: ignore[attr-defined]
    return np.fromiter((s.seconds * 1_000_000_000 + s.nanos for s in stamps), dtype=np.int64, count=len(stamps))


def load_run(path: str | Path, topics: set[str] | None = None, label: str | None = None) -> Run:
    """Open ``path`` (``RecordingError`` if it is missing or damaged) and read ``topics`` (all if None)."""
    path = Path(path)
    recording = open_recording(path)
    by_topic = recording.by_topic(topics)
    metadata = recording.metadata
    notes: list[str] = []
    if recording.truncated:
        notes.append("the file has no footer (the recorder was stopped): read front to back up to the damage")
    vehicle = _vehicle(metadata, notes)
    return Run(
        path=path,
        label=label or path.stem,
        topics=by_topic,
        vehicle=vehicle,
        gamma_w_per_n1_5=_gamma(metadata, vehicle, notes),
        metadata=metadata,
        params=_params(recording.attachments, notes),
        notes=notes,
    )


def live_run(path: Path, metadata: dict[str, dict[str, str]], attachments: dict[str, tuple[str, bytes]]) -> Run:
    """A run with no messages yet, of a recording being written with this metadata and these
    attachments: each live batch is a copy of it with its topics (:func:`dataclasses.replace`)."""
    notes: list[str] = []
    vehicle = _vehicle(metadata, notes)
    return Run(
        path=path,
        label=path.stem,
        topics={},
        vehicle=vehicle,
        gamma_w_per_n1_5=_gamma(metadata, vehicle, notes),
        metadata=metadata,
        params=_params(attachments, notes),
        notes=notes,
        live=True,
    )


def _vehicle(metadata: dict[str, dict[str, str]], notes: list[str]) -> VehicleSpec:
    """The vehicle the recording carries in its ``vehicle`` metadata, else the paper's."""
    text = metadata.get("vehicle", {}).get("spec_toml")
    if text is None:
        notes.append("no vehicle spec in the recording's metadata: drawn as the paper's reference vehicle")
        return load_vehicle()
    try:
        return parse_vehicle(tomllib.loads(text))
    except (tomllib.TOMLDecodeError, SpecError) as exc:
        notes.append(f"the recording's vehicle spec does not load ({exc}): drawn as the paper's reference vehicle")
        return load_vehicle()


def _gamma(metadata: dict[str, dict[str, str]], vehicle: VehicleSpec, notes: list[str]) -> float:
    raw = metadata.get("calibration", {}).get("gamma_w_per_n1_5")
    try:
        gamma = float(json.loads(raw)) if raw is not None else math.nan
    except (ValueError, TypeError):
        gamma = math.nan
    if math.isfinite(gamma) and gamma > 0:
        return gamma
    notes.append(
        f"no rotor calibration in the metadata: power from the vehicle's gamma {vehicle.rotor.gamma_w_per_n1_5:g}"
    )
    return vehicle.rotor.gamma_w_per_n1_5


def _params(attachments: dict[str, tuple[str, bytes]], notes: list[str]) -> dict[str, float]:
    """The first attached PX4 .params file, as name -> value."""
    for name, (media_type, data) in attachments.items():
        if media_type != PARAMS_MEDIA_TYPE:
            continue
        try:
            return {e.name: e.value for e in parse_params(data.decode("utf-8", "replace"), name)}
        except ParamError as exc:
            notes.append(f"the attached {name} does not parse ({exc})")
    return {}
