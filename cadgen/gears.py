"""Involute spur gears for the laser cutter.

The tooth geometry comes from py_gearworks (build123d-based): true involute
flanks from the base circle, tip and root circles, backlash, pressure angle,
profile shift, and -- what matters for the 14..16 tooth gears the layout
likes -- the *undercut* a rack cutter would make (its trochoid), so that a
small gear's root clears its mate's tip without changing the centre distance
``m (z1 + z2) / 2``. We use it rather than our own generator because writing
a correct trochoidal undercut is exactly the hard part, and py_gearworks is
tested on it; README says what it costs in speed.

Gears are cached by their parameters: a module's D and A are equal, and a
figure uses few tooth counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from cadgen.fabrication import Fabrication
from solver.mechanism import Mechanism, Mesh


@dataclass(frozen=True)
class GearSpec:
    """A spur gear.

    Attributes:
        teeth: Tooth count.
        module_mm: Module.
        thickness_mm: Face width (the sheet thickness).
        pressure_angle_deg: Pressure angle.
        backlash_mm: Backlash of a pair, split equally between the two gears
            (each tooth is thinned by half of it at the pitch circle).
    """

    teeth: int
    module_mm: float = 1.0
    thickness_mm: float = 3.0
    pressure_angle_deg: float = 20.0
    backlash_mm: float = 0.1

    @property
    def pitch_radius(self) -> float:
        """Pitch radius, mm."""
        return self.module_mm * self.teeth / 2

    @property
    def base_radius(self) -> float:
        """Base circle radius, mm."""
        return self.pitch_radius * math.cos(math.radians(self.pressure_angle_deg))

    @property
    def tip_radius(self) -> float:
        """Tip (addendum) radius, mm."""
        return self.pitch_radius + self.module_mm

    @property
    def root_radius(self) -> float:
        """Root (dedendum) radius, mm (py_gearworks' default dedendum 1.2 m)."""
        return self.pitch_radius - 1.2 * self.module_mm


def center_distance(a: GearSpec, b: GearSpec) -> float:
    """Standard centre distance ``m (z1 + z2) / 2``."""
    return a.module_mm * (a.teeth + b.teeth) / 2


def contact_ratio(a: GearSpec, b: GearSpec) -> float:
    """Transverse contact ratio of a pair at the standard centre distance."""
    alpha = math.radians(a.pressure_angle_deg)
    c = center_distance(a, b)
    num = (math.sqrt(a.tip_radius**2 - a.base_radius**2) + math.sqrt(b.tip_radius**2 - b.base_radius**2)
           - c * math.sin(alpha))
    return num / (math.pi * a.module_mm * math.cos(alpha))


@lru_cache(maxsize=64)
def gear_solid(spec: GearSpec):  # noqa: ANN201 - build123d Part
    """The gear as a build123d solid (no bore), centred on the origin, from z = 0 up.

    A tooth's centre line lies along +x.
    """
    import py_gearworks as pgw

    # py_gearworks takes backlash as a coefficient of the module, for one gear.
    g = pgw.SpurGear(
        number_of_teeth=spec.teeth,
        module=spec.module_mm,
        height=spec.thickness_mm,
        pressure_angle=math.radians(spec.pressure_angle_deg),
        backlash=spec.backlash_mm / 2 / spec.module_mm,
        enable_undercut=True,
    )
    part = g.build_part()
    # Put a tooth's centre line on +x (py_gearworks puts a tooth space there at angle 0).
    phase = _tooth_phase(part, spec)
    if abs(phase) > 1e-9:
        import build123d as bd

        part = part.rotate(bd.Axis.Z, -math.degrees(phase))
    return part


def _tooth_phase(part, spec: GearSpec) -> float:  # noqa: ANN001
    """Polar angle of the tooth centre nearest +x."""
    pts = _top_outline(part)
    r = np.hypot(pts[:, 0], pts[:, 1])
    ang = np.arctan2(pts[:, 1], pts[:, 0])
    tip = r > spec.tip_radius - 0.05 * spec.module_mm
    pitch = 2 * np.pi / spec.teeth
    # Tip points cluster around tooth centres; fold them into one pitch and average on the circle.
    folded = np.angle(np.mean(np.exp(1j * spec.teeth * ang[tip]))) / spec.teeth
    return float((folded + pitch / 2) % pitch - pitch / 2)


def _top_outline(part, per_edge: int = 6) -> np.ndarray:  # noqa: ANN001
    import build123d as bd

    top = part.faces().sort_by(bd.Axis.Z)[-1]
    pts = []
    for e in top.outer_wire().edges():
        for t in np.linspace(0, 1, per_edge, endpoint=False):
            v = e.position_at(t)
            pts.append((v.X, v.Y))
    pts = np.array(pts)
    # Counter-clockwise order.
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    return pts if area > 0 else pts[::-1]


@lru_cache(maxsize=64)
def gear_outline(spec: GearSpec, per_edge: int = 6) -> np.ndarray:
    """The gear's outline as a dense counter-clockwise polygon, mm (for the DXF)."""
    return _top_outline(gear_solid(spec), per_edge)


def involute_deviation(points: np.ndarray, spec: GearSpec) -> float:
    """Largest normal distance (mm) of outline points on the involute flanks from the analytic involute.

    Points between the base circle (or the root, if higher) and just below
    the tip are assigned to their flank; each flank's involute is fitted by
    its one free parameter (its angular position) and the normal distance
    ``rho * d_theta * cos(alpha_rho)`` measured.
    """
    rb = spec.base_radius
    lo = max(rb, spec.root_radius) + 0.15 * spec.module_mm
    hi = spec.tip_radius - 0.1 * spec.module_mm
    r = np.hypot(points[:, 0], points[:, 1])
    ang = np.arctan2(points[:, 1], points[:, 0])
    sel = (r > lo) & (r < hi)
    rho, th = r[sel], ang[sel]
    a_rho = np.arccos(rb / rho)
    inv = np.tan(a_rho) - a_rho
    pitch = 2 * np.pi / spec.teeth
    # Tooth index and side: fold the angle into the pitch around the nearest tooth centre (+x is a centre).
    k = np.round(th / pitch)
    local = th - k * pitch
    side = np.sign(local)
    worst = 0.0
    for kk in np.unique(k):
        for s in (-1.0, 1.0):
            m = (k == kk) & (side == s)
            if m.sum() < 3:
                continue
            # On flank s: local = s * (c - inv(rho)) for a constant c (half-thickness angle + inv(alpha)).
            c = np.mean(s * local[m] + inv[m])
            d_theta = s * local[m] + inv[m] - c
            worst = max(worst, float(np.max(np.abs(rho[m] * d_theta * np.cos(a_rho[m])))))
    return worst


def gear_pairs(mech: Mechanism, fab: Fabrication) -> list[dict[str, Any]]:
    """Every meshing pair of the mechanism: centre distance as placed, its error and the contact ratio."""
    out = []
    for j in mech.joints_of(Mesh):
        a, b = mech.part(j.parent), mech.part(j.child)
        sa = GearSpec(a.teeth, a.module_mm, a.thickness_mm, fab.pressure_angle_deg, fab.backlash_mm)
        sb = GearSpec(b.teeth, b.module_mm, b.thickness_mm, fab.pressure_angle_deg, fab.backlash_mm)
        pa, pb = mech.part(a.axle).position_mm, mech.part(b.axle).position_mm
        actual = ((pa[0] - pb[0]) ** 2 + (pa[1] - pb[1]) ** 2) ** 0.5
        out.append({"pair": f"{a.id} / {b.id}", "teeth": [a.teeth, b.teeth],
                    "center_mm": actual, "center_error_mm": actual - center_distance(sa, sb),
                    "contact_ratio": contact_ratio(sa, sb)})
    return out
