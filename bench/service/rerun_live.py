"""A trial job's flight streamed to Rerun while it flies: ``POST /api/trials`` with ``"live": true``.

The job does what ``bench trial --live web`` does (:class:`~bench.dashboards.live.LiveView`, the
replay's own converter, tapped on the flight's recorder through ``run_trial(on_recorder=...)``),
with the view's servers owned by the job:

* **Opt-in, and bounded.** A view is Rerun's own server process (the page and the data's gRPC
  server, keeping up to 1 GiB for a page that opens late) and a thread that decodes and converts
  every message the flight records, in the service's interpreter beside the simulated autopilot and
  the event loop that answers the e-stop. That is not free, so a job streams only when asked, and
  at most :attr:`LiveViews.most` at once (``bench serve --live-jobs``, default
  :attr:`~bench.service.config.ServiceConfig.live_jobs`:
  the bench has one vehicle); one more is a 503 naming ``live`` before any job exists.
* **Loopback only, always.** Rerun's servers have no authentication: both listen on 127.0.0.1 on
  ports free when the job starts, whatever ``--host`` the service has. Beyond loopback the
  operator reaches them through an SSH tunnel (the job's ``live.reach`` spells the command); the
  service does not proxy them (a browser cannot send the service's token with the page's own
  requests to Rerun's gRPC server, and the token never goes in a URL).
* **Its life is the job's.** The view is opened on the job's own thread when the job begins (a
  viewer that does not start fails the job before anything flies), its URL is in the job as the API
  shows it (``live_url``, ``live``) while it runs, and it is closed when the flight is over, however
  it ended (landed, cancelled, e-stopped, failed): the rest sent, the server stopped, its ports
  freed, all before the job's end is written. The e-stop never waits on it: it stops the flight, and
  the view is closed after the flight has landed. The server also gets SIGTERM should the job's
  thread end without closing it (Linux, ``PR_SET_PDEATHSIG``), and with the service.
"""

from __future__ import annotations

import logging
import socket
import threading
from dataclasses import dataclass, field
from typing import Any

from bench.errors import UserError
from bench.service.config import ServiceConfig
from bench.service.problems import HTTPProblem

log = logging.getLogger(__name__)

#: where Rerun's servers listen, whatever the service's own host
LIVE_HOST = "127.0.0.1"
RETRY_AFTER_S = 10


class TooManyLive(HTTPProblem):
    """503 naming ``live``: every live view this service allows is in use (or it allows none)."""

    def __init__(self, most: int, jobs: list[int]) -> None:
        if most == 0:
            text = "live: this service streams no job live (bench serve --live-jobs 0); ask without live"
            super().__init__(503, text, "live")
            return
        streaming = ", ".join(str(j) for j in jobs) or "one starting"
        text = (
            f"live: at most {most} live job{'s' if most != 1 else ''} at once (bench serve --live-jobs), "
            f"streaming now: job {streaming}; ask without live, or try again when it has ended"
        )
        super().__init__(503, text, "live", {"Retry-After": str(RETRY_AFTER_S)})


@dataclass
class Reservation:
    """One of the service's live views, held from the request until the job's view is closed."""

    views: LiveViews
    job_id: int | None = None
    _released: bool = field(default=False, repr=False)

    def release(self) -> None:
        """Give the slot back (again: nothing)."""
        self.views._release(self)


class LiveViews:
    """The service's live views: at most ``most`` at once (one per app, on ``app.state.live_views``)."""

    def __init__(self, config: ServiceConfig) -> None:
        self.most = config.live_jobs
        self.config = config
        self._lock = threading.Lock()
        self._held: list[Reservation] = []

    def reserve(self) -> Reservation:
        """A slot, or :class:`TooManyLive` at once (nothing waits for one)."""
        with self._lock:
            if len(self._held) >= self.most:
                raise TooManyLive(self.most, [r.job_id for r in self._held if r.job_id is not None])
            reservation = Reservation(self)
            self._held.append(reservation)
            return reservation

    def _release(self, reservation: Reservation) -> None:
        with self._lock:
            if not reservation._released:
                reservation._released = True
                self._held.remove(reservation)

    @property
    def in_use(self) -> int:
        with self._lock:
            return len(self._held)

    def reach(self, web_port: int, grpc_port: int) -> str:
        """How an operator reaches a view on 127.0.0.1: here, or from elsewhere through an SSH tunnel."""
        tunnel = f"-L {web_port}:127.0.0.1:{web_port} -L {grpc_port}:127.0.0.1:{grpc_port}"
        if self.config.loopback:
            return (
                f"Rerun's servers listen on {LIVE_HOST} only (they have no authentication): open live_url on "
                f"this machine, or from another one through an SSH tunnel (ssh -N {tunnel} THIS-MACHINE)"
            )
        host = self.config.host if self.config.host not in ("0.0.0.0", "::") else socket.gethostname()
        return (
            f"Rerun's servers listen on {LIVE_HOST} only (they have no authentication; the service's token "
            f"does not cover them): from another machine, ssh -N {tunnel} {host}, then open live_url there"
        )


class JobLiveView:
    """One job's view: opened on the job's thread, closed when its flight is over."""

    def __init__(self, views: LiveViews, reservation: Reservation, job_id: int) -> None:
        from bench.dashboards.convert import free_tcp_port  # on 127.0.0.1 (LIVE_HOST)
        from bench.dashboards.live import LiveView

        self.views, self.reservation, self.job_id = views, reservation, job_id
        reservation.job_id = job_id
        self.web_port = free_tcp_port()
        self.view = LiveView("web", web_port=self.web_port, echo=lambda line: log.warning("job %s: %s", job_id, line))
        self.shown: dict[str, Any] | None = None

    def open(self) -> dict[str, Any]:
        """Start Rerun's server (``UserError`` naming ``live`` when it does not start: its process is
        ended); what the job shows of it (:class:`~bench.service.models.LiveOut`)."""
        try:
            url = self.view.open()
        except UserError as exc:  # said as the job's, not the command line's
            raise UserError(f"live: the job's Rerun viewer did not start ({exc})", field="live") from exc
        except Exception as exc:
            raise UserError(
                f"live: the job's Rerun viewer did not start ({type(exc).__name__}: {exc})", field="live"
            ) from exc
        grpc_url = self.view.grpc_url or ""
        grpc_port = int(grpc_url.rsplit(":", 1)[1].split("/")[0]) if grpc_url else 0
        self.shown = {
            "url": url,
            "grpc_url": grpc_url,
            "host": LIVE_HOST,
            "web_port": self.web_port,
            "grpc_port": grpc_port,
            "reach": self.views.reach(self.web_port, grpc_port),
        }
        return self.shown

    def close(self) -> str:
        """The rest sent, the server stopped (its ports freed), the slot given back; one line of what was sent."""
        try:
            return self.view.close()
        finally:
            self.reservation.release()
