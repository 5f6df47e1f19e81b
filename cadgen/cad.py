"""Solids of every part and the placed assembly (build123d on the shared OCP).

Reads only the mechanism (:class:`solver.mechanism.Mechanism`). Laser parts come from 2D profiles
(:mod:`cadgen.profiles`, gears from :mod:`cadgen.gears`) extruded by the
sheet thickness; stock parts are modelled from their catalogue dimensions,
accurately enough for collision checks, not for manufacture. Every part is
placed by the kinematic model (:func:`solver.kinematics.simulate`) at a crank
angle, in its limb's plane, at its layer along the plane normal.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import build123d as bd
import numpy as np

from cadgen.fabrication import Fabrication
from cadgen.gears import GearSpec, gear_outline, gear_solid
from cadgen.profiles import Hole, Profile, bar, hull_plate
from parts_catalog import load_catalog
from solver.kinematics import Poses
from solver.mechanism import (
    Axle, Belt, BevelPair, CouplerBar, CrankBar, CrankHandle, LaserPart, Limb, LinkPlate, Mechanism, Part, Pulley,
    RockerBar, SpurGear)


COLORS = {
    "spur_gear": "orange", "crank_bar": "royalblue", "rocker_bar": "royalblue", "coupler_bar": "deepskyblue",
    "link_plate": "burlywood", "body_plate": "tan", "pulley": "silver", "belt": "black", "axle": "gray",
    "bevel_pair": "gold", "crank_handle": "sienna", "shoulder_plate": "wheat",
}


def _plane_coords(limb: Limb, point: np.ndarray) -> tuple[float, float]:
    o, e1, e2 = (np.asarray(v, dtype=float) for v in (limb.origin_mm, limb.e1, limb.e2))
    d = np.asarray(point, dtype=float) - o
    return float(d @ e1), float(d @ e2)


def crank_trace(mech: Mechanism, limb: Limb) -> tuple[float, float]:
    """In-plane position of the crank's drive for a limb (:func:`solver.layout.crank_trace`)."""
    from solver.layout import crank_trace as trace

    o = np.asarray(limb.origin_mm, dtype=float)
    return _plane_coords(limb, trace(limb.plane, o, np.asarray(mech.crank.position_mm, dtype=float)))


def _axle_diameter(mech: Mechanism, p: Part) -> float:
    ax = mech.get_part(p.axle)
    return float(ax.diameter_mm) if isinstance(ax, Axle) else 5.0


def laser_profiles(mech: Mechanism, fab: Fabrication) -> dict[str, Profile]:
    """2D profiles of every laser-cut part, by part id."""
    out: dict[str, Profile] = {}
    pin = fab.pin_diameter_mm
    w = fab.bar_width_mm
    for p in mech.parts_of(LaserPart):
        pid = p.id
        axle_d = _axle_diameter(mech, p)
        if isinstance(p, SpurGear):
            spec = GearSpec(p.teeth, p.module_mm, p.thickness_mm, fab.pressure_angle_deg, fab.backlash_mm)
            pts = gear_outline(spec)
            out[pid] = Profile(pid, [(float(x), float(y), 0.0) for x, y in pts],
                               (Hole(0.0, 0.0, axle_d, keyed=bool(p.fixed_to_axle)),), "gear", True,
                               f"{pid} z{p.teeth}")
        elif isinstance(p, LinkPlate):
            out[pid] = _link_plate(mech, p, fab)
        elif isinstance(p, (CrankBar, RockerBar)):
            L = float(p.length_mm)
            out[pid] = bar(pid, L, w, [Hole(0.0, 0.0, axle_d, keyed=True), Hole(L, 0.0, pin)])
        elif isinstance(p, CouplerBar):
            L = float(p.length_mm)
            out[pid] = bar(pid, L, w, [Hole(0.0, 0.0, pin), Hole(L, 0.0, pin)])
        elif isinstance(p, CrankHandle):
            L = float(p.length_mm)
            out[pid] = bar(pid, L, float(p.width_mm), [Hole(0.0, 0.0, 5.0, keyed=True), Hole(L, 0.0, 5.0)])
    for limb in mech.limbs:
        out[f"{limb.name}/body_plate"] = _body_plate(mech, limb, fab)
    return out


def _link_plate(mech: Mechanism, p: LinkPlate, fab: Fabrication) -> Profile:
    """A link plate along +x from its joint: holes for every axle fixed in it."""
    L = float(p.length_mm)
    xs = [0.0, L]
    holes = [Hole(0.0, 0.0, _axle_diameter(mech, p), keyed=p.axle is not None)]
    for q in mech.parts_of(Axle):
        if q.carrier == p.link:
            x, y = q.position_mm
            if math.hypot(x, y) < 1e-6:
                continue  # the link's own joint (already a hole)
            holes.append(Hole(float(x), float(y), float(q.diameter_mm)))
            xs.append(float(x))
    return bar(p.id, max(xs), max(fab.bar_width_mm, 2 * fab.plate_margin_mm), holes, kind="plate")


def _body_plate(mech: Mechanism, limb: Limb, fab: Fabrication) -> Profile:
    """The plate on the body carrying a limb's root module, its joint and the crank's drive."""
    centers = [(0.0, 0.0)]
    holes = []
    for q in mech.parts_of(Axle, limb.name):
        if q.carrier == "body":
            x, y = (float(v) for v in q.position_mm)
            centers.append((x, y))
            holes.append(Hole(x, y, float(q.diameter_mm)))
    tx, ty = crank_trace(mech, limb)
    if not any(math.hypot(h.x - tx, h.y - ty) < 1e-6 for h in holes):  # a mitre pair's output axle is there
        centers.append((tx, ty))
        holes.append(Hole(tx, ty, 5.0))
    if not any(math.hypot(h.x, h.y) < 1e-6 for h in holes):
        holes.append(Hole(0.0, 0.0, 5.0))
    return hull_plate(f"{limb.name}/body_plate", centers, fab.plate_margin_mm, holes)


def profile_solid(profile: Profile, thickness: float, kerf: float = 0.0, clearance: float = 0.0) -> bd.Part:
    """Extrude a profile (contours as lines and arcs) by ``thickness`` along +z."""
    wires = []
    for c in profile.contours(kerf, clearance):
        edges = []
        n = len(c)
        for i in range(n):
            x0, y0, b = c[i]
            x1, y1, _ = c[(i + 1) % n]
            if math.hypot(x1 - x0, y1 - y0) < 1e-9:
                continue
            if b == 0:
                edges.append(bd.Edge.make_line((x0, y0), (x1, y1)))
            else:
                mid = _arc_mid(x0, y0, x1, y1, b)
                edges.append(bd.Edge.make_three_point_arc((x0, y0), mid, (x1, y1)))
        wires.append(bd.Wire(edges))
    face = bd.Face(wires[0], wires[1:])
    return bd.extrude(face, thickness)


def gear_part(spec: GearSpec, hole: Hole, clearance: float) -> bd.Part:
    """A gear solid with its bore (round, or D-shaped when keyed)."""
    solid = copy.deepcopy(gear_solid(spec))
    bore = Profile("bore", [(0, 0, 0)], (hole,), "hole").contours(0.0, clearance)[1]
    # The hole's contour extruded is the cutter (OCC orients a face from a wire either way).
    cutter = profile_solid(Profile("bore", bore), spec.thickness_mm + 2).moved(bd.Location((0, 0, -1)))
    return solid - cutter


def _arc_mid(x0: float, y0: float, x1: float, y1: float, b: float) -> tuple[float, float]:
    mx, my = (x0 + x1) / 2, (y0 + y1) / 2
    dx, dy = x1 - x0, y1 - y0
    # Sagitta = bulge * chord / 2; a counter-clockwise arc (positive bulge) lies right of its chord.
    L = math.hypot(dx, dy)
    s = b * L / 2
    return (mx + s * dy / L, my - s * dx / L)


def _pulley_solid(cat_part) -> bd.Part:  # noqa: ANN001
    """A GT2 pulley: flange, toothed body (as its outer cylinder), flange, hub; z from 0."""
    fl = 1.0
    body_w = cat_part.belt_width_mm + 1.0
    od, fd = cat_part.outer_diameter_mm, cat_part.flange_diameter_mm
    s = bd.Cylinder(fd / 2, fl, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    s += bd.Pos(0, 0, fl) * bd.Cylinder(od / 2, body_w, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    s += bd.Pos(0, 0, fl + body_w) * bd.Cylinder(fd / 2, fl, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    hub_len = max(cat_part.width_mm - body_w - 2 * fl, 1.0)
    s += bd.Pos(0, 0, 2 * fl + body_w) * bd.Cylinder(cat_part.hub_diameter_mm / 2, hub_len,
                                                     align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    s -= bd.Cylinder(cat_part.bore_mm / 2, 100)
    return s


def _belt_solid(c1: tuple[float, float], r1: float, c2: tuple[float, float], r2: float, width: float) -> bd.Part:
    """A closed belt round two pulleys: the ring between two tangent hulls, in plane coordinates."""
    def hull(d: float) -> bd.Face:
        pts = []
        for (cx, cy), r in ((c1, r1 + d), (c2, r2 + d)):
            for a in np.linspace(0, 2 * np.pi, 48, endpoint=False):
                pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        from cadgen.profiles import _convex_hull

        h = _convex_hull(np.array(pts))
        return bd.Face(bd.Wire.make_polygon([bd.Vector(x, y, 0) for x, y in h], close=True))

    ring = hull(0.63) - hull(-0.75)  # GT2: belt back 0.63 mm outside the pitch line, teeth 0.75 inside
    return bd.extrude(ring, width)


def _bevel_solid(g, side: int = -1) -> bd.Part:  # noqa: ANN001
    """A mitre pair as two 45-degree cones meeting at right angles (catalogue sizes).

    Frame: origin at the common apex, on the crank shaft, which runs along local y; the output gear
    on the local z axis (the plane normal), its back face a pitch radius out at z = r; the shaft's gear
    on the ``side`` (-1 or +1) of the apex along y, which sets the output's sense of rotation.
    """
    r = g.pitch_diameter_mm / 2
    fw = g.face_width_mm
    top = max(r - fw * math.sin(math.radians(45)), 0.5)
    cone = bd.Cone(top, r, fw, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MAX))  # base at z = 0
    out = cone.moved(bd.Location((0, 0, r)))
    # Base at y = side * r, narrowing towards the apex.
    shaft_gear = (bd.Rot(-90 * side, 0, 0) * cone).moved(bd.Location((0, side * r, 0)))
    return out + shaft_gear


@dataclass
class Placed:
    """A solid placed in the assembly."""

    id: str
    limb: str | None
    group: str
    kind: str
    solid: Any


@dataclass
class Instance:
    """A part's solid in its own frame and its placement at each sampled crank angle.

    Attributes:
        id: Part id.
        limb: Its limb (None for the crank).
        group: Its module (``m1``...), ``drive``, ``links``, ``body`` or ``crank``.
        kind: Part kind.
        solid: The solid in the part's own frame.
        matrices: ``(n, 4, 4)`` placements in body axes, one per crank angle.
        z_range: Extent along its limb's plane normal (None for the crank's parts).
        axle: The axle it sits on, if any.
    """

    id: str
    limb: str | None
    group: str
    kind: str
    solid: Any
    matrices: np.ndarray
    z_range: tuple[float, float] | None
    axle: str | None


def _frames(limb: Limb, uv: np.ndarray, ang: np.ndarray, z: float) -> np.ndarray:
    """(n, 4, 4) placements: in-plane positions ``uv`` (n, 2), angles (n,), layer height z."""
    o, e1, e2, nrm = (np.asarray(v, dtype=float) for v in (limb.origin_mm, limb.e1, limb.e2, limb.normal))
    n = ang.shape[0]
    x = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
    zc = np.broadcast_to(nrm, (n, 3))
    y = np.cross(zc, x)
    origin = o + uv[:, :1] * e1 + uv[:, 1:2] * e2 + z * nrm
    m = np.zeros((n, 4, 4))
    m[:, :3, 0], m[:, :3, 1], m[:, :3, 2], m[:, :3, 3] = x, y, zc, origin
    m[:, 3, 3] = 1.0
    return m


def part_instances(mech: Mechanism, fab: Fabrication, poses: Poses) -> list[Instance]:
    """Every part as one solid in its own frame, with its placement at each crank angle of ``poses``."""
    cat = load_catalog(fab.catalog)
    T = float(mech.sheet.thickness_mm)
    profiles = laser_profiles(mech, fab)
    n = poses.crank.shape[0]
    out: list[Instance] = []
    cache: dict[Any, Any] = {}
    zero = np.zeros(n)

    def hand(limb: Limb) -> float:
        e1, e2, nrm = (np.asarray(v, dtype=float) for v in (limb.e1, limb.e2, limb.normal))
        return float(np.sign(np.cross(e1, e2) @ nrm))

    def fixed_uv(uv: tuple[float, float]) -> np.ndarray:
        return np.broadcast_to(np.asarray(uv, dtype=float), (n, 2))

    for p in mech.parts:
        pid = p.id
        if p.limb is None:
            continue
        limb = mech.limb(p.limb)
        group = p.module or ("drive" if "/drive/" in pid else "links")
        z0 = float(p.z_mm[0]) if p.z_mm is not None else 0.0
        zr = (float(p.z_mm[0]), float(p.z_mm[1])) if p.z_mm is not None else None
        solid = None
        uv = ang = None
        if pid in profiles:
            prof = profiles[pid]
            if isinstance(p, SpurGear):
                spec = GearSpec(p.teeth, p.module_mm, T, fab.pressure_angle_deg, fab.backlash_mm)
                key = ("gear", spec, prof.holes[0])
                if key not in cache:
                    cache[key] = gear_part(spec, prof.holes[0], fab.clearance_mm)
            else:
                key = ("laser", pid)
                if key not in cache:
                    cache[key] = profile_solid(prof, T, 0.0, fab.clearance_mm)
            solid = cache[key]
            if isinstance(p, LinkPlate):
                uv, ang = poses.link_origin[p.link], poses.link_angle[p.link]
            else:
                uv, ang = poses.part_center[pid], poses.part_angle[pid]
        elif isinstance(p, Pulley):
            cp = cat.get(p.catalog_id)
            key = ("pulley", cp.id)
            if key not in cache:
                cache[key] = _pulley_solid(cp)
            solid = cache[key]
            uv = poses.part_center[pid] if pid in poses.part_center else fixed_uv(crank_trace(mech, limb))
            ang = poses.part_angle.get(pid, zero)
        elif isinstance(p, Belt):
            a, b = (mech.part(q) for q in p.pulleys)
            ca = tuple(poses.part_center[a.id][0]) if a.id in poses.part_center else crank_trace(mech, limb)
            cb = tuple(poses.part_center[b.id][0]) if b.id in poses.part_center else crank_trace(mech, limb)
            ra, rb = cat.get(a.catalog_id).pitch_radius_mm, cat.get(b.catalog_id).pitch_radius_mm
            h = hand(limb)
            solid = _belt_solid((ca[0], h * ca[1]), ra, (cb[0], h * cb[1]), rb, cat.get(p.catalog_id).width_mm)
            # A belt's pulleys sit on axles fixed in one carrier: the loop moves with that carrier.
            carrier = p.carrier or "body"
            uv = poses.link_origin.get(carrier, np.zeros((n, 2)))
            ang = poses.link_angle.get(carrier, zero)
            z0 += 2.0
            zr = (z0, z0 + cat.get(p.catalog_id).width_mm)
        elif isinstance(p, Axle):
            zlo, zhi = (float(v) for v in p.z_mm)
            key = ("axle", p.diameter_mm, zhi - zlo)
            if key not in cache:
                cache[key] = bd.Cylinder(p.diameter_mm / 2, zhi - zlo,
                                         align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
            solid = cache[key]
            uv, ang, z0 = poses.part_center[pid], zero, zlo
        elif isinstance(p, BevelPair):
            g = cat.get(p.catalog_id)
            solid = _bevel_solid(g, int(p.shaft_side if p.shaft_side is not None else -1))
            uv, ang, z0 = poses.part_center[pid], zero, float(p.shaft_z_mm)
            zr = (z0 - g.outer_diameter_mm / 2, z0 + g.pitch_diameter_mm / 2)
        if solid is None:
            continue
        out.append(Instance(pid, p.limb, group, p.kind, solid, _frames(limb, np.asarray(uv), np.asarray(ang), z0),
                            zr, p.axle))
    for limb in mech.limbs:
        pid = f"{limb.name}/body_plate"
        solid = profile_solid(profiles[pid], T, 0.0, fab.clearance_mm)
        out.append(Instance(pid, limb.name, "body", "body_plate", solid, _frames(limb, np.zeros((n, 2)), zero, 0.0),
                            (0.0, T), None))
    # The crank shaft along the body's left axis through every limb's stack, and its handle outside them all.
    crank = np.asarray(mech.crank.position_mm, dtype=float)
    ys = [float(lb.origin_mm[1]) + float(lb.normal[1]) * float(z)
          for lb in mech.limbs for p in mech.parts_of(Part, lb.name) if p.z_mm is not None for z in p.z_mm]
    # A mitre pair's shaft gear sits on the shaft beside its limb's joint: the shaft reaches past it.
    ys += [float(lb.origin_mm[1]) + s * cat.get(p.catalog_id).outer_diameter_mm
           for lb in mech.limbs for p in mech.parts_of(BevelPair, lb.name) for s in (-1.0, 1.0)]
    y0, y1 = min(ys) - 4.0, max(ys) + 4.0
    shaft = bd.Cylinder(2.5, y1 - y0, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    m = np.zeros((n, 4, 4))
    m[:, :3, 0], m[:, :3, 1], m[:, :3, 2] = (1, 0, 0), (0, 0, -1), (0, 1, 0)
    m[:, :3, 3] = (crank[0], y0, crank[2])
    m[:, 3, 3] = 1
    out.append(Instance("crank/shaft", None, "crank", "axle", shaft, m, None, "crank/shaft"))
    handle = profile_solid(profiles["crank/handle"], T, 0.0, fab.clearance_mm)
    c = poses.crank * mech.crank.sense
    mh = np.zeros((n, 4, 4))
    mh[:, 0, 0], mh[:, 2, 0] = np.cos(c), -np.sin(c)
    mh[:, 0, 1], mh[:, 2, 1] = -np.sin(c), -np.cos(c)  # y = z x x: a proper rotation
    mh[:, 1, 2] = 1.0
    mh[:, :3, 3] = (crank[0], y1 - T, crank[2])
    mh[:, 3, 3] = 1
    out.append(Instance("crank/handle", None, "crank", "crank_handle", handle, mh, None, "crank/shaft"))
    return out


def _location(m: np.ndarray) -> bd.Location:
    x, z, o = m[:3, 0], m[:3, 2], m[:3, 3]
    return bd.Location(bd.Plane(origin=tuple(o), x_dir=tuple(x), z_dir=tuple(z)))


def place(instances: list[Instance], pose: int = 0) -> list[Placed]:
    """The instances' solids placed at one of their sampled crank angles.

    Deep copies: parts of one size share a solid, and STEP would give shared shapes one name.
    """
    return [Placed(i.id, i.limb, i.group, i.kind, copy.deepcopy(i.solid).moved(_location(i.matrices[pose])))
            for i in instances]


def assembly_compound(name: str, placed: list[Placed]) -> bd.Compound:
    """A tree automaton > limb > module > part of named, coloured solids.

    The placed solids are labelled and coloured in place; they must not share shapes (STEP would give
    shared shapes one name), which :func:`place` sees to.
    """
    tree: dict[str, dict[str, list]] = {}
    for pl in placed:
        solid = pl.solid
        solid.label = pl.id.replace("/", "_")
        solid.color = bd.Color(COLORS.get(pl.kind, "gray"))
        tree.setdefault(pl.limb or "body", {}).setdefault(pl.group, []).append(solid)
    limbs = []
    for limb, groups in tree.items():
        mods = []
        for gname, solids in groups.items():
            mod = bd.Compound(children=solids)
            mod.label = f"{limb}_{gname}"
            mods.append(mod)
        lc = bd.Compound(children=mods)
        lc.label = limb
        limbs.append(lc)
    top = bd.Compound(children=limbs)
    top.label = name
    return top
