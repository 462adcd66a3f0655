"""The one palette (conf/palette/paper.yaml) as matplotlib colours or Rerun RGB(A) tuples.

Figures, recordings and the HTML report read colours only through this module, so a colour
is changed in one place (the config) and nowhere else.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

KEYS = ("open", "closed", "desired", "ol_with_cl_map", "cl_with_ol_map", "published")


def hex_color(palette: Mapping[str, Any], key: str) -> str:
    """The hex colour of `key` ('open', 'closed', ...); a KeyError names the allowed keys."""
    if key not in palette:
        raise KeyError(f"palette has no colour {key!r}; allowed: {sorted(palette)}")
    return str(palette[key])


def rgb(hex_str: str, alpha: int | None = None) -> tuple[int, ...]:
    """'#rrggbb' -> (r, g, b) or (r, g, b, a), 0..255."""
    h = hex_str.lstrip("#")
    if len(h) != 6:
        raise ValueError(f"colour {hex_str!r} is not '#rrggbb'")
    out = tuple(int(h[i : i + 2], 16) for i in (0, 2, 4))
    return out + (int(alpha),) if alpha is not None else out


def muscle_colors(palette: Mapping[str, Any]) -> list[str]:
    return [str(c) for c in palette["muscles"]]


def row_color(palette: Mapping[str, Any], controller: str, map_name: str | None = None) -> str:
    """A (controller, map) row's colour: own-loop maps take the loop colour; switched maps (paper
    fig. 9) take green (open loop, CL map) and red (closed loop, OL map)."""
    if controller == "open" and map_name == "cl_map":
        return hex_color(palette, "ol_with_cl_map")
    if controller == "closed" and map_name == "ol_map":
        return hex_color(palette, "cl_with_ol_map")
    return hex_color(palette, controller)
