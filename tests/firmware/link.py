"""A raw line link to a stand for the conformance cases: write a line, read what comes back.

No driver in between (the cases are the protocol document's, byte for byte); both stands -- the
Python twin and the emulated firmware -- are opened the same way, on their pty.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import serial

from bench.devices.stand import protocol as p
from bench.devices.stand.base import Sample


@dataclass
class Link:
    """pyserial on a stand's pty, splitting what arrives into lines."""

    port_path: str
    kind: str
    ser: serial.Serial = field(init=False)
    pending: bytes = b""
    #: complete lines read but not yet handed out (those after a reply, in the same read)
    backlog: list[bytes] = field(default_factory=list)
    #: samples and events seen while waiting for replies (in order)
    samples: list[Sample] = field(default_factory=list)
    events: list[p.Event] = field(default_factory=list)
    #: '\n' bytes written: the number of command lines this link has given the stand
    newlines_sent: int = 0

    def __post_init__(self) -> None:
        self.ser = serial.Serial(self.port_path, p.BAUD, timeout=0.02)

    def close(self) -> None:
        self.ser.close()

    def lines(self, timeout_s: float) -> list[bytes]:
        """Every complete line arriving within ``timeout_s`` (at least one read)."""
        deadline = time.monotonic() + timeout_s
        out, self.backlog = self.backlog, []
        while True:
            self.pending += self.ser.read(max(1, self.ser.in_waiting))
            *done, self.pending = self.pending.split(b"\n")
            out += done
            if time.monotonic() >= deadline:
                return out

    def write(self, raw: bytes) -> None:
        """Every write goes here, so ``newlines_sent`` counts the command lines the stand was given."""
        self.ser.write(raw)
        self.newlines_sent += raw.count(b"\n")

    def send_raw(self, raw: bytes) -> None:
        self.write(raw)

    def reply(self, raw: bytes, timeout_s: float = 3.0) -> p.Reply:
        """Write ``raw`` and return the first reply line (samples and events on the way are kept)."""
        self.write(raw)
        return self.next_reply(timeout_s)

    def next_reply(self, timeout_s: float = 3.0) -> p.Reply:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = self.lines(0.0)
            for i, line in enumerate(got):
                msg = p.parse_line(line)
                if isinstance(msg, p.Reply):
                    self.backlog = got[i + 1 :] + self.backlog  # what came after it is the caller's to read
                    return msg
                if isinstance(msg, Sample):
                    self.samples.append(msg)
                else:
                    self.events.append(msg)
        raise AssertionError(f"{self.kind}: no reply within {timeout_s} s")

    def ask(self, name: str, *args: object) -> p.Reply:
        return self.reply(p.encode_command(name, *args))

    def stream(self, seconds_stand: float, timeout_s: float = 20.0) -> list[Sample]:
        """The samples of ``seconds_stand`` of stand time from now on (the stream must be on)."""
        self.samples.clear()
        got: list[Sample] = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.lines(0.05):
                msg = p.parse_line(line)
                if isinstance(msg, Sample):
                    got.append(msg)
                elif isinstance(msg, p.Event):
                    self.events.append(msg)
            if len(got) > 1 and got[-1].t_s - got[0].t_s >= seconds_stand:
                return got
            self.write(p.encode_command("PING"))  # keep the watchdog fed; replies are skipped
        raise AssertionError(f"{self.kind}: {len(got)} samples in {timeout_s} s")
