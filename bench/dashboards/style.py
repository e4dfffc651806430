"""Colours and series names, so that every dashboard draws rotor i, arm i and a run alike."""

from __future__ import annotations

from dataclasses import dataclass

Rgb = tuple[int, int, int]

#: rotor / arm i (index i - 1): the same colour in the 3-D view and in every plot
ARM_COLORS: tuple[Rgb, ...] = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40))
#: north, east, down (x, y, z)
AXIS_COLORS: tuple[Rgb, ...] = ((214, 39, 40), (44, 160, 44), (31, 119, 180))
TRUTH: Rgb = (120, 120, 120)
ESTIMATE: Rgb = (230, 120, 0)
DECIDED: Rgb = (148, 103, 189)
BODY: Rgb = (90, 90, 100)
TRAJECTORY: Rgb = (100, 160, 230)
SETPOINT: Rgb = (255, 60, 160)
PAYLOAD: Rgb = (200, 160, 60)


@dataclass(frozen=True)
class RunStyle:
    """How one run's series are told apart when runs are compared."""

    #: appended to every series name ("" for a single run)
    tag: str = ""
    #: 0 for the first run; later runs are drawn lighter
    index: int = 0

    def name(self, name: str) -> str:
        return f"{name} ({self.tag})" if self.tag else name

    def color(self, rgb: Rgb) -> Rgb:
        """The colour for this run: the first run's as given, later runs blended half-way to white."""
        if self.index == 0:
            return rgb
        r, g, b = rgb
        return ((r + 255) // 2, (g + 255) // 2, (b + 255) // 2)

    def colors(self, rgbs: tuple[Rgb, ...] | list[Rgb]) -> list[Rgb]:
        return [self.color(c) for c in rgbs]


def lighter(rgb: Rgb) -> Rgb:
    """A paler shade of the same colour (the commanded beside the measured)."""
    r, g, b = rgb
    return ((2 * r + 255) // 3, (2 * g + 255) // 3, (2 * b + 255) // 3)
