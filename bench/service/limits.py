"""Bounds on the heavy reads, so no mix of requests can crowd out the service's own answers.

A sync route runs in the thread pool every sync route shares (anyio's, 40 threads). A ``.rrd``
conversion holds its thread for seconds of CPU, so 80 of them at once used to fill the pool and keep
everything else waiting (the e-stop took 9.1 s). Here each kind of heavy work has its own slots and
its own threads, and the waiting is done on the event loop, not in a pool thread:

* :attr:`Limits.conversions` - ``GET /api/recordings/NAME/rrd`` when the ``.rrd`` must be made:
  :data:`CONVERSIONS` at once, :data:`CONVERSIONS_WAITING` more wait at most :data:`WAIT_S`; the
  conversion runs in a worker process of its own (:class:`~concurrent.futures.ProcessPoolExecutor`,
  at a lower priority: :data:`WORKER_NICENESS`), so its seconds of Python never hold the service's
  interpreter lock, and the CPU goes to the service's own work first;
* :attr:`Limits.downloads` - the files served (an MCAP, an ``.rrd``, a plot): :data:`DOWNLOADS` at
  once, each slot held until its last byte is sent;
* :attr:`Limits.probes` - ``GET /api/devices?probe=true`` (it opens every idle device): one at a time.

Beyond that a request is answered 503 at once, with ``Retry-After`` (:class:`Overloaded`), the
slots of the others untouched. And the shared pool itself is cut to :data:`POOL_THREADS`
(:func:`bound_the_pool`): the sync routes' work is Python, so more threads add no throughput, only
more threads asking for the interpreter lock each time the event loop wants it back; a sync route
beyond them waits its turn on the loop. The e-stop and the device status use none of this: they run on the
event loop and never wait on a thread (:mod:`.estop`).
"""

from __future__ import annotations

import asyncio
import multiprocessing
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Annotated, Any, TypeVar

import anyio
import anyio.to_thread
from fastapi import Depends
from fastapi.requests import HTTPConnection
from starlette.background import BackgroundTask
from starlette.responses import FileResponse
from starlette.types import Receive, Scope, Send

from bench.service.problems import HTTPProblem

T = TypeVar("T")

#: conversions at once (each is CPU-bound Python: more only share the same cores), and waiting
CONVERSIONS, CONVERSIONS_WAITING = 1, 4
#: files sent at once
DOWNLOADS = 8
#: device probes at once
PROBES = 1
#: threads of the pool the sync routes share (anyio's default: 40)
POOL_THREADS = 2
#: how long a request waits for a slot before it is told to come back, s
WAIT_S = 30.0
RETRY_AFTER_S = 5


class Overloaded(HTTPProblem):
    """503: every slot of this kind of work is taken; try again after ``Retry-After`` seconds."""

    def __init__(self, what: str, field: str | None = None) -> None:
        super().__init__(
            503, f"busy: {what}; try again in {RETRY_AFTER_S} s", field, {"Retry-After": str(RETRY_AFTER_S)}
        )


class Slots:
    """``slots`` of one kind of work at once on threads of its own, ``waiting`` more queued on the loop."""

    def __init__(
        self, what: str, slots: int, waiting: int = 0, wait_s: float = WAIT_S, *, processes: bool = False
    ) -> None:
        self.what = what
        #: run the work in worker processes (started on first use) instead of threads
        self.processes = processes
        self._pool: ProcessPoolExecutor | None = None
        self.wait_s = wait_s
        self.max_waiting = waiting
        self.slots = slots
        #: a semaphore, not a capacity limiter: a file's slot is released by whichever task sends its end
        self._slots = anyio.Semaphore(slots)
        self._threads = anyio.CapacityLimiter(slots)
        self._waiting = 0

    @property
    def busy(self) -> int:
        return self.slots - self._slots.value

    async def acquire(self) -> None:
        """A slot, or :class:`Overloaded` (all taken and the queue full, or none freed in ``wait_s``)."""
        if self._slots.value >= 1:
            await self._slots.acquire()
            return
        if self._waiting >= self.max_waiting:
            raise Overloaded(f"{self.busy} {self.what} running and {self._waiting} waiting")
        self._waiting += 1
        try:
            with anyio.fail_after(self.wait_s):
                await self._slots.acquire()
        except TimeoutError:
            raise Overloaded(f"no {self.what} slot came free in {self.wait_s:g} s") from None
        finally:
            self._waiting -= 1

    def release(self) -> None:
        self._slots.release()

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` on a thread (or in a worker process) of this kind's own, once a slot is free."""
        await self.acquire()
        try:
            if self.processes:
                if self._pool is None:
                    spawn = multiprocessing.get_context("spawn")  # no copy of the service's threads and locks
                    self._pool = ProcessPoolExecutor(
                        max_workers=self.slots, mp_context=spawn, initializer=_background_priority
                    )
                return await asyncio.get_running_loop().run_in_executor(self._pool, fn, *args)
            return await anyio.to_thread.run_sync(fn, *args, limiter=self._threads)
        finally:
            self.release()

    def close(self) -> None:
        """Stop the worker processes (at shutdown)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    async def file(
        self,
        path: Path,
        *,
        media_type: str,
        filename: str | None = None,
        headers: Mapping[str, str] | None = None,
        background: BackgroundTask | None = None,
    ) -> FileResponse:
        """``path`` as a response that holds one of these slots until it has been sent."""
        await self.acquire()
        return _SlotFile(self, path, media_type=media_type, filename=filename, headers=headers, background=background)


#: the worker processes' niceness: heavy reads give the CPU up to the service's own work (the job
#: threads, the e-stop) whenever both want it
WORKER_NICENESS = 10


def _background_priority() -> None:
    import contextlib
    import os

    with contextlib.suppress(OSError, AttributeError):
        os.nice(WORKER_NICENESS)


class _SlotFile(FileResponse):
    def __init__(self, slots: Slots, path: Path, **kwargs: Any) -> None:
        self._slot_owner: Slots | None = slots
        try:
            super().__init__(path, **kwargs)
        except BaseException:
            slots.release()
            raise

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            owner, self._slot_owner = self._slot_owner, None
            if owner is not None:
                owner.release()


class Limits:
    """The service's bounds (one per app, on ``app.state.limits``)."""

    def __init__(self) -> None:
        self.conversions = Slots("conversions to .rrd", CONVERSIONS, CONVERSIONS_WAITING, processes=True)
        self.downloads = Slots("downloads", DOWNLOADS, DOWNLOADS)
        self.probes = Slots("device probes", PROBES)

    def close(self) -> None:
        self.conversions.close()


def bound_the_pool() -> None:
    """Cut the event loop's default thread pool (where every sync route runs) to :data:`POOL_THREADS`;
    called in the app's lifespan, on the loop that serves it."""
    anyio.to_thread.current_default_thread_limiter().total_tokens = POOL_THREADS


async def get_limits(conn: HTTPConnection) -> Limits:
    """The app's :class:`Limits` (``async``: read on the event loop, no pool thread asked for it)."""
    limits: Limits = conn.app.state.limits
    return limits


LimitsDep = Annotated[Limits, Depends(get_limits)]
