"""The MCAP recorder: catalogue topics, protobuf messages with their schemas embedded.

::

    with Recorder("run.mcap", metadata, attachments) as rec:
        rec.write("/vehicle/rotors", rotor_state)          # log time = time.time_ns()
        rec.write("/vehicle/state", state, log_time_ns=t)  # or the caller's clock

Crash safety: the open chunk is finished and handed to the OS every ``flush_period_s`` by a
background thread, and by :meth:`Recorder.write` itself once a flush is ``2 * flush_period_s``
overdue (a starved thread). With the default 0.1 s, a ``kill -9`` loses at most the last
~0.2 s; ``bench recover`` restores the rest. :meth:`Recorder.write` is thread-safe.

A disk that refuses a write (full, gone) never raises out of :meth:`Recorder.write` (a flight's
telemetry keeps going): the recorder stops writing, counts what it drops, and :meth:`Recorder.close`
raises one :class:`~bench.errors.RecordingError` saying why, the file cut where the disk refused.

A *tap* (:meth:`Recorder.tap`) is handed every message written (its bytes, as written), on the
writer's thread: a live view (``bench trial --live``) puts it on a queue of its own and returns.
A tap that raises is dropped with one log line; the recording goes on.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType

from google.protobuf.message import Message

import bench
from bench.errors import RecorderClosed, RecordingError, UnknownTopic
from bench.telemetry.mcap_writer import ChunkWriter
from bench.telemetry.schemas import ENCODING, schema_data
from bench.telemetry.topics import catalogue_entry

log = logging.getLogger(__name__)

Metadata = dict[str, dict[str, str]]
#: what a tap is handed: topic, message class, the serialized message, log time (ns); it must return at once
Tap = Callable[[str, type[Message], bytes, int], None]
#: attachment name -> (media type, bytes)
Attachments = dict[str, tuple[str, bytes]]


class Recorder:
    """Records catalogue topics to one MCAP file; use as a context manager."""

    def __init__(
        self,
        path: str | Path,
        metadata: Metadata | None = None,
        attachments: Attachments | None = None,
        flush_period_s: float = 0.1,
    ) -> None:
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period_s}")
        self.path = Path(path)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"cannot create recording {self.path}: {exc.strerror}") from exc
        self._writer = ChunkWriter(self._file)
        #: topic -> (message class, channel id); filled on the first write of each topic
        self._channels: dict[str, tuple[type[Message], int]] = {}
        self._schema_ids: dict[type[Message], int] = {}
        self._register_lock = threading.Lock()
        self._closed = False
        self._period_s = flush_period_s
        self._overdue_at = time.monotonic() + 2 * flush_period_s
        #: the disk's refusal, once a write failed; messages dropped since
        self._failed: OSError | None = None
        self._dropped = 0
        #: the metadata records and attachments written (a tap's reader wants them: the vehicle, the params)
        self.metadata: Metadata = {}
        self.attachments: Attachments = {}
        self._tap: Tap | None = None
        try:
            self._writer.start(library=f"bench/{bench.__version__}")
            for name, data in (metadata or {}).items():
                self.add_metadata(name, data)
            for name, (media_type, blob) in (attachments or {}).items():
                self.add_attachment(name, media_type, blob)
            self._writer.flush()  # the header and metadata reach the disk first
        except BaseException:
            self._file.close()
            raise
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name=f"recorder-flush:{self.path.name}", daemon=True)
        self._flusher.start()

    def write(self, topic: str, msg: Message, log_time_ns: int | None = None) -> None:
        """Record ``msg`` on ``topic`` (``UnknownTopic`` if not catalogued or of the wrong type)."""
        if log_time_ns is None:
            log_time_ns = time.time_ns()
        data = msg.SerializeToString()
        if self._failed is not None:  # the disk refused: dropped, and said at close
            self._dropped += 1
        else:
            channel = self._channels.get(topic)
            if channel is None or channel[0] is not type(msg):
                channel = self._channel_for(topic, msg)
            self._writer.add_message(channel[1], log_time_ns, data, log_time_ns)
            if time.monotonic() >= self._overdue_at:
                self.flush()
        tap = self._tap
        if tap is not None:
            try:
                tap(topic, type(msg), data, log_time_ns)
            except Exception:
                self._tap = None
                log.exception("the recorder's tap failed and was dropped; the recording goes on")

    def tap(self, tap: Tap | None) -> None:
        """Hand every message written from now on to ``tap`` too (None: no more)."""
        self._tap = tap

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record; values are converted with ``str``."""
        record = {str(k): str(v) for k, v in data.items()}
        self._writer.add_metadata(name, record)
        self.metadata[name] = record

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """Attach a file (a .params file, a calibration, a spec) to the recording."""
        self._writer.add_attachment(name, media_type, bytes(data), log_time_ns=time.time_ns())
        self.attachments[name] = (media_type, bytes(data))

    def flush(self) -> None:
        """Finish the open chunk and hand it to the OS (no fsync); a refusal of the disk stops the recording."""
        self._overdue_at = time.monotonic() + 2 * self._period_s
        if self._failed is not None:
            return
        try:
            self._writer.flush()
        except OSError as exc:
            self._failed = exc

    def close(self) -> None:
        """Stop the flusher and finish the file (summary, indexes, footer); idempotent."""
        with self._register_lock:
            if self._closed:
                return
            self._closed = True
            self._channels = {}
        self._stop.set()
        self._flusher.join()
        try:
            if self._failed is None:
                self._writer.finish()
        except OSError as exc:
            self._failed = exc
        finally:
            try:
                self._file.close()
            except OSError as exc:
                self._failed = self._failed or exc
        if self._failed is not None:
            raise RecordingError(
                f"cannot write recording {self.path.name} ({self._failed.strerror or self._failed}): it is cut "
                f"where the disk refused, {self._dropped} messages after that dropped"
            )

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self._period_s):
            self.flush()

    def _channel_for(self, topic: str, msg: Message) -> tuple[type[Message], int]:
        """Register the channel of ``topic`` on its first write, after checking the catalogue."""
        entry = catalogue_entry(topic)
        if entry is None:
            raise UnknownTopic(f"topic {topic!r} is not in the catalogue (bench/telemetry/topics.py)")
        if type(msg) is not entry.message_type:
            raise UnknownTopic(
                f"topic {topic!r} carries {entry.message_type.DESCRIPTOR.full_name}, not {type(msg).__name__}"
            )
        with self._register_lock:
            if self._closed:
                raise RecorderClosed(f"recorder {self.path} is closed")
            channel = self._channels.get(topic)
            if channel is None:
                schema_id = self._schema_ids.get(entry.message_type)
                if schema_id is None:
                    schema_id = self._writer.register_schema(
                        entry.message_type.DESCRIPTOR.full_name, ENCODING, schema_data(entry.message_type)
                    )
                    self._schema_ids[entry.message_type] = schema_id
                channel = (entry.message_type, self._writer.register_channel(topic, ENCODING, schema_id))
                self._channels[topic] = channel
            return channel
