"""The one colour palette of the 3-D views: every view draws a category in its colour.

A category is what a drawn thing *is* for safeplan (the nominal object, the region the
data allow it to be in, an obstacle, a sensed contact, ...); the legend of every view
lists the categories it uses, in this order, so the same colour means the same thing
in the task view and the scenario view.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PALETTE", "Colour", "colour"]


@dataclass(frozen=True)
class Colour:
    """How one category is drawn.

    Attributes:
        rgb: 0xRRGGBB.
        opacity: 1 opaque; below 1 translucent (the swept hull, so the object shows).
        legend: the legend's text for the category.
    """

    rgb: int
    opacity: float
    legend: str

    @property
    def css(self) -> str:
        """``#rrggbb``."""
        return f"#{self.rgb:06x}"


#: category -> colour, in legend order. The swept hull's amber is the one strongly
#: saturated warm hue of the palette (the browser tests look for it in screenshots).
PALETTE: dict[str, Colour] = {
    "nominal": Colour(0x1F6FD1, 1.0, "object at its nominal pose"),
    "swept": Colour(0xF29A0C, 0.38, "inflated: swept hull (every pose the data allow)"),
    "obstacle": Colour(0x9AA3A8, 1.0, "obstacle"),
    "robot": Colour(0xC9D3DE, 1.0, "robot link (collision geometry)"),
    "visual": Colour(0xB7C2CF, 1.0, "robot link (visual mesh)"),
    "robot_hull": Colour(0x6C8EBF, 0.22, "robot link collision geometry (what is checked)"),
    "contact": Colour(0x1E9E4A, 1.0, "sensed contact: point, normal, error bound"),
    "separation": Colour(0x8A3FC7, 1.0, "separating direction (directional test)"),
    "closest": Colour(0xE0245E, 1.0, "closest approach along the path"),
}


def colour(category: str) -> Colour:
    """The colour of ``category`` (a key of :data:`PALETTE`)."""
    return PALETTE[category]
