"""The simulated autopilot's parameter store: names, types, values and their MAVLink indices.

The table is loaded from ``firmware_params/morphing_quad.params`` (the committed source the
sim boots with, shipped as package data: :data:`bench.shipped.PARAMS_FILE`), optionally overlaid
by another .params file (``bench sim --params FILE``).
Indices follow the file order, which the generator (:mod:`bench.sim.mavlink.airframe_file`)
keeps alphabetical as PX4 does.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from pathlib import Path

from bench import shipped
from bench.devices.vehicle import param_codec
from bench.devices.vehicle.params_file import ParamEntry, make_entry, read_params
from bench.errors import ParamError

#: the parameter file the simulated airframe boots with
FIRMWARE_PARAMS = shipped.PARAMS_FILE


class ParamTable:
    """Ordered parameters with lookup by name and by MAVLink param_index."""

    def __init__(self, entries: Iterable[ParamEntry]) -> None:
        self._entries: list[ParamEntry] = []
        self._index: dict[str, int] = {}
        for entry in entries:
            if entry.name in self._index:
                raise ParamError(f"parameter {entry.name} appears twice")
            self._index[entry.name] = len(self._entries)
            self._entries.append(entry)

    @classmethod
    def load(
        cls,
        path: str | Path = FIRMWARE_PARAMS,
        overlay: str | Path | None = None,
        *,
        under: Mapping[str, float] | None = None,
        only: Collection[str] | None = None,
    ) -> tuple[ParamTable, list[str]]:
        """The table of ``path`` with ``overlay``'s values on top; also the overlay's names new to ``path``.

        ``under`` (e.g. a gain set) replaces values of ``path`` before the overlay, so the overlay
        wins for the names it sets; its names must be in ``path`` (:class:`ParamError`). An
        overlay name the base file lacks is appended (served, like any parameter); an overlay row
        whose type differs from the base raises :class:`ParamError`.

        ``only`` (the stock firmware's names) keeps just those rows of ``path``, and an overlay name
        outside it is skipped (still returned among the new names) rather than appended: PX4's own
        ``param load`` ignores a name it does not have (``src/lib/parameters/parameters.cpp``,
        ``param_import_callback``: "ignoring unrecognised parameter").
        """
        entries = read_params(path)
        table = cls(entries if only is None else [e for e in entries if e.name in only])
        for name, value in (under or {}).items():
            table.set(name, value)
        added: list[str] = []
        if overlay is not None:
            for entry in read_params(overlay):
                current = table.get(entry.name)
                if current is None and only is not None:
                    added.append(entry.name)
                elif current is None:
                    table._index[entry.name] = len(table._entries)
                    table._entries.append(entry)
                    added.append(entry.name)
                elif current.type != entry.type:
                    raise ParamError(f"{overlay}: {entry.name} has type {entry.type}, the firmware's is {current.type}")
                else:
                    table.set(entry.name, entry.value)
        return table, added

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def get(self, name: str) -> ParamEntry | None:
        """The entry called ``name``, or None."""
        i = self._index.get(name)
        return None if i is None else self._entries[i]

    def index_of(self, name: str) -> int:
        """The param_index of ``name`` (KeyError if unknown)."""
        return self._index[name]

    def at(self, index: int) -> ParamEntry | None:
        """The entry at param_index ``index``, or None if out of range."""
        return self._entries[index] if 0 <= index < len(self._entries) else None

    def set(self, name: str, value: float) -> ParamEntry:
        """Store a new value (validated against the parameter's type) and return the new entry."""
        i = self._index.get(name)
        if i is None:
            raise ParamError(f"unknown parameter {name}")
        old = self._entries[i]
        if not param_codec.is_valid_value(value, old.type):
            raise ParamError(f"{name}: {value!r} is not a valid {param_codec.TYPE_NAMES[old.type]}")
        entry = make_entry(name, value, old.type)
        self._entries[i] = entry
        return entry

    def entries(self) -> list[ParamEntry]:
        """All entries in index order (a copy)."""
        return list(self._entries)

    def values(self) -> dict[str, float]:
        """name -> value, the form :class:`bench.sim.vehicle.vehicle.SimVehicle` takes."""
        return {e.name: e.value for e in self._entries}
