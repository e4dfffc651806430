"""Which PX4 a flight controller runs, told from its parameter list: the one definition.

``modified`` is the PX4 with the companion's model contract, the ``MQ_*`` parameters of
``firmware_params/README.md`` (mass, CoG, inertia, arm angles taken in flight); ``stock`` is PX4
as it ships, with none of them. The simulated firmware has both personalities
(:mod:`bench.sim.vehicle.param_defs`); the companion reads a real flight controller's list at
connect (:class:`~.companion_link.CompanionLink`) and tells them apart with :func:`firmware_of`.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Literal, get_args

Firmware = Literal["modified", "stock"]
FIRMWARES: tuple[Firmware, ...] = get_args(Firmware)
#: the prefix of the names only the modified firmware has
MODIFIED_PREFIX = "MQ_"
#: the modified firmware's model contract: every one listed means the modified firmware
MODEL_CONTRACT = frozenset(
    {"MQ_CTRL_MODE", "MQ_MASS", "MQ_COG_X", "MQ_COG_Y"}
    | {f"MQ_J{a}" for a in ("XX", "YY", "ZZ", "XY", "XZ", "YZ")}
    | {f"MQ_ARM{n}_DEG" for n in range(1, 5)}
)


def firmware_of(names: Collection[str]) -> Firmware:
    """``modified`` when ``names`` (a flight controller's parameter list) hold the whole model
    contract, else ``stock``."""
    return "modified" if all(name in names for name in MODEL_CONTRACT) else "stock"
