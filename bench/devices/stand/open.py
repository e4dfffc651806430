"""``open_stand(connection_string)``: the stand's own backends, chosen by connection string.

    serial:///dev/ttyACM0?baud=1000000        the pyserial driver on a real stand (or a twin's pty)
    replay://recordings/stand_sweep.mcap     play a recording back (``?strict=1``: stop at the first divergence)

``sim://`` (start the simulated stand first) is the rig's job: :func:`bench.connect.open_stand`.
"""

from __future__ import annotations

from bench.devices.stand.base import SafetyLimits, Stand
from bench.devices.stand.hw import DEFAULT_BAUD, SerialStand
from bench.devices.stand.replay import ReplayStand
from bench.devices.uri import parse
from bench.errors import BadConnectionString

_OPTIONS = {"serial": ("baud",), "replay": ("strict", "timing", "speed")}


def open_stand(
    connection: str, *, limits: SafetyLimits | None = None, slew_us_per_s: float | None = 500.0, watchdog_s: float = 1.0
) -> Stand:
    """Open the stand named by ``connection`` (``BadConnectionString`` / ``DeviceError`` if it cannot)."""
    cs = parse(connection, allowed=tuple(_OPTIONS))
    cs.check_options(_OPTIONS[cs.scheme])
    if cs.scheme == "replay":
        timing = cs.option("timing", "fast")
        if timing not in ("fast", "recorded"):
            raise BadConnectionString(f"{cs.raw}: timing must be fast or recorded", field="timing")
        stand = ReplayStand(
            cs.target,
            strict=cs.option("strict", "0") in ("1", "true", "yes"),
            timing=timing,  # type: ignore[arg-type]  # checked above
            speed=cs.float_option("speed", 1.0),
        )
        if limits is not None:
            stand.set_limits(limits)
        return stand
    baud = cs.int_option("baud", DEFAULT_BAUD)
    return SerialStand(cs.target, baud, limits=limits, slew_us_per_s=slew_us_per_s, watchdog_s=watchdog_s)
