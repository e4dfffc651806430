"""The pseudo-terminal a simulated serial device sits behind, and its optional symlink.

A simulator serves the master side; any serial tool (dynamixel-sdk, pyserial, a vendor's GUI)
opens :attr:`PtyLink.port_path`, or the symlink ``link_path`` made to it, as a serial port.
"""

from __future__ import annotations

import contextlib
import os
import tty
from pathlib import Path

from bench.errors import DeviceError


class PtyLink:
    """A raw-mode pty pair (master non-blocking) plus an optional symlink to the slave."""

    def __init__(self, link_path: str | Path | None = None) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.port_path = os.ttyname(self.slave)
        self.link_path = Path(link_path) if link_path is not None else None
        if self.link_path is not None:
            if self.link_path.is_symlink():
                self.link_path.unlink()  # a stale link from an earlier run
            elif self.link_path.exists():
                self._close_fds()
                raise DeviceError(f"{self.link_path} exists and is not a symlink; not replacing it", field="link")
            try:
                self.link_path.symlink_to(self.port_path)
            except OSError as exc:
                self._close_fds()
                raise DeviceError(
                    f"{self.link_path}: cannot make the link to the pty ({exc.strerror or exc})", field="link"
                ) from None

    def close(self) -> None:
        """Close both ends and remove the symlink if it still points at this pty; idempotent."""
        self._close_fds()
        if self.link_path is not None:
            try:
                if self.link_path.is_symlink() and os.readlink(self.link_path) == self.port_path:
                    self.link_path.unlink()
            except OSError:
                pass

    def _close_fds(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self.master = self.slave = -1
