"""Is every laser part strong enough in its sheet? Walls round holes and gear tooth tips, as cut.

Measured on the part as it comes off the laser (the DXF's paths are offset by half the kerf, so the part is
its nominal outline, holes with their clearance): the thinnest wood between a hole and the outline or
another hole, and each gear's tooth tip land. A part below the fabrication
settings' minimum is named with its figure, so a maker can change the setting that makes it weak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cadgen.fabrication import Fabrication
from cadgen.profiles import Profile, contour_points
from solver.geometry import edge_distance


@dataclass(frozen=True)
class PartStrength:
    """One laser part's thinnest wall and (gears) tooth tip, mm, as cut."""

    part: str
    wall_mm: float | None
    tip_mm: float | None


def thinnest_wall(profile: Profile, kerf: float, clearance: float) -> float | None:
    """Least wood between any hole and the outline or another hole, mm (None: no holes)."""
    cs = profile.contours(kerf, clearance)
    if len(cs) < 2:
        return None
    polys = [contour_points(c, 3.0) for c in cs]
    outer, holes = polys[0], polys[1:]
    best = math.inf
    for k, h in enumerate(holes):
        best = min(best, float(edge_distance(h, outer).min()))
        for h2 in holes[k + 1:]:
            best = min(best, float(edge_distance(h, h2).min()), float(edge_distance(h2, h).min()))
    return best


def tooth_tip(profile: Profile, teeth: int, tip_radius: float, kerf: float) -> float:
    """Width of the narrowest tooth tip land of a gear's cut outline, mm (arc length near the tip circle).

    The land is where the outline lies within 2 % of a module of its largest radius.
    """
    pts = contour_points(profile.contours(kerf)[0], 3.0)
    r = np.hypot(pts[:, 0], pts[:, 1])
    top = r.max()
    near = r > top - 0.02 * (2 * tip_radius / (teeth + 2))
    ang = np.unwrap(np.arctan2(pts[:, 1], pts[:, 0]))
    # Runs of consecutive outline points on the tip circle: one per tooth.
    widths = []
    idx = np.nonzero(near)[0]
    if idx.size == 0:
        return 0.0
    runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
    if len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == len(pts) - 1:  # the run round the start
        runs = [np.concatenate([runs[-1], runs[0]])] + runs[1:-1]
    for run in runs:
        a = ang[run]
        span = float(np.abs(np.angle(np.exp(1j * (a.max() - a.min())))))
        widths.append(span * top)
    return float(min(widths)) if widths else 0.0


def strengths(profiles: dict[str, Profile], gears: dict[str, tuple[int, float]], fab: Fabrication
              ) -> list[PartStrength]:
    """Every laser part's thinnest wall and every gear's tooth tip (``gears``: id -> (teeth, tip radius))."""
    out = []
    for pid, prof in sorted(profiles.items()):
        tip = None
        if pid in gears:
            teeth, tip_r = gears[pid]
            tip = tooth_tip(prof, teeth, tip_r, 0.0)
        out.append(PartStrength(pid, thinnest_wall(prof, 0.0, fab.clearance_mm), tip))
    return out
