"""What a conversion produces, and the two ways of sending it to Rerun.

A converter turns each recorded topic into :class:`Columns` (one entity's rows, each row the
instances logged at one time) and :class:`Static` items (logged once, outside time). Nothing here
knows the topics; :func:`send` writes the columns with ``rr.send_columns`` (one call per entity),
:func:`log_rows` writes the same data one ``rr.log`` per row: the slow baseline the benchmark
(``benchmarks/bench_replay.py``) runs beside it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr

from bench.dashboards.layout import LOG_TIME, SAMPLE_TIME

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class Times:
    """The two timelines of a topic's rows: when each message was recorded and when it was measured."""

    #: MCAP log time, ns since the epoch
    log_time_ns: IntArray
    #: the message's own timestamp, ns from the run's zero (start, or the alignment event)
    sample_time_ns: IntArray

    def __len__(self) -> int:
        return len(self.log_time_ns)

    def take(self, rows: npt.NDArray[np.intp] | npt.NDArray[np.bool_]) -> Times:
        """The times of some rows only."""
        return Times(self.log_time_ns[rows], self.sample_time_ns[rows])

    def index_columns(self) -> list[rr.TimeColumn]:
        return [
            rr.TimeColumn(LOG_TIME, timestamp=self.log_time_ns.astype("datetime64[ns]")),
            rr.TimeColumn(SAMPLE_TIME, duration=self.sample_time_ns.astype("timedelta64[ns]")),
        ]


@dataclass(frozen=True)
class Columns:
    """Rows of one archetype on one entity, as columns.

    ``fields`` maps archetype field names (``vectors``, ``scalars`` ...) to the instances of every
    row, concatenated (first axis: instance). Row ``i`` holds ``instances[i]`` of them (default:
    one each). Only the given fields are written: the others keep what was logged before (a
    partial update, e.g. arrow origins at the arm samples and vectors at the rotor samples).
    """

    entity: str
    archetype: type[rr.AsComponents]
    times: Times
    fields: Mapping[str, Any]
    instances: IntArray | None = None
    #: what the rows come from, for the run notes and the tests (e.g. "/vehicle/rotors")
    source: str = ""

    @property
    def rows(self) -> int:
        return len(self.times)

    def row_slices(self) -> Iterable[slice]:
        """The instances of each row."""
        if self.instances is None:
            return (slice(i, i + 1) for i in range(self.rows))
        ends = np.cumsum(self.instances)
        return (slice(int(end - n), int(end)) for end, n in zip(ends, self.instances, strict=True))


@dataclass(frozen=True)
class Static:
    """Logged once, valid at every time: styles, the body box, the whole trajectory, documents."""

    entity: str
    value: rr.AsComponents


Item = Columns | Static


@dataclass
class Conversion:
    """Everything a conversion sends, and what it noted on the way."""

    items: list[Item] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def columns(self) -> list[Columns]:
        return [item for item in self.items if isinstance(item, Columns)]

    def add(self, *items: Item) -> None:
        self.items.extend(items)


def moved_under(item: Item, root: str) -> Item:
    """The same item on the entity path inside ``root``."""
    if not root:
        return item
    return replace(item, entity=f"{root}/{item.entity}")


def send(items: Sequence[Item], stream: rr.RecordingStream) -> None:
    """Write the items column-wise: one ``send_columns`` per :class:`Columns`."""
    for item in items:
        if isinstance(item, Static):
            stream.log(item.entity, item.value, static=True)
            continue
        if item.rows == 0:
            continue
        columns = item.archetype.columns(**item.fields)  # type: ignore[attr-defined]
        if item.instances is not None:
            columns = columns.partition(item.instances)
        rr.send_columns(item.entity, indexes=item.times.index_columns(), columns=columns, recording=stream)


def log_rows(items: Sequence[Item], stream: rr.RecordingStream) -> None:
    """Write the same items one ``rr.log`` per row (the baseline :func:`send` is measured against)."""
    for item in items:
        if isinstance(item, Static):
            stream.log(item.entity, item.value, static=True)
            continue
        build = item.archetype.from_fields  # type: ignore[attr-defined]
        log_times, sample_times = item.times.log_time_ns, item.times.sample_time_ns
        for i, rows in enumerate(item.row_slices()):
            stream.set_time(LOG_TIME, timestamp=np.datetime64(int(log_times[i]), "ns"))
            stream.set_time(SAMPLE_TIME, duration=np.timedelta64(int(sample_times[i]), "ns"))
            stream.log(item.entity, build(**{name: values[rows] for name, values in item.fields.items()}))
