"""The frame and stand: the body plates joined into one rigid frame by tie rods, standing on a base.

The paper's torso is the stationary link; here it is the body plates of the limbs whose planes are
parallel (the plates normal to the crank's axis), joined by M4 threaded tie rods with a washer and nut
clamping each face of each plate. The two outermost plates that can reach the table grow feet whose tabs
stand in slots of a horizontal base plate below everything that moves.

Where the rods and feet may go is found on the solids as the mechanism moves: every part (and its
motion over the sampled crank angles) is projected along the crank's axis onto a raster, and a rod is put
where its washers and nuts clear every part it passes by ``clearance_mm`` plus a sweep allowance, and where
the plates grown to reach it (and to reach the floor) clear every part in their own layer. The planned
parts go into the mechanism (:class:`solver.mechanism.TieRod`, :class:`~solver.mechanism.Nut`,
:class:`~solver.mechanism.Washer`, :class:`~solver.mechanism.BasePlate`), so the STEP, BOM, cut list and
the assembly check see them like every other part; :func:`cadgen.collide.check_collisions` then verifies the
plan at every sampled angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cadgen.fabrication import Fabrication
from parts_catalog import load_catalog
from solver.mechanism import (Axle, BasePlate, BearingPlate, BevelPair, Collar, LinkPlate, Mechanism, Nut, Pin, Rigid,
                              RubberFoot, Spacer, Stud, TieRod, Washer)
from solver.mechanism.build import (bearing_gap, bracket_collar,  # bearing plates' gap, brackets' place
                                    bracket_z, fastener)

ROD_NUT = "M4-NUT"
ROD_WASHER = "M4-WASHER"
ROD_STOCK_PROFILE = "threaded"
RASTER_MM = 0.5
MAX_PLAN_POSES = 72  # the frame is planned on at most this many of the sampled crank angles, evenly spread
# Between sampled crank angles a part moves on; the plan keeps this much more room than the clearance.
SWEEP_ALLOWANCE_MM = 2.0
ROD_SPACING_MM = 50.0  # the two rods at least this far apart (with the crank shaft: three bearing points)
FLOOR_GAP_MM = 8.0  # the lowest moving point above the base
FOOT_HEIGHT_MM = 12.0
FOOT_WIDTH_MM = 120.0
TAB_WIDTH_MM = 10.0
BASE_MARGIN_MM = 10.0
WASHER_GAP_MM = 0.05  # drawn a hair off the plate's face: a clamp, not an overlap
SEAT_GAP_MM = 0.05  # a foot drawn a hair above the base it stands on (and its tabs as far from the slots' ends)
# A lengthened axle ends this far inside a laminated bearing plate's far face: the legs' axles, in line, keep
# twice this between their ends and each keeps this much from the partner plate (the clearance the check asks
# of parts in relative motion); each still bears on two thirds of its 3 mm plate.
AXLE_END_INSET_MM = 1.0
MIN_BEARING_MM = 1.0  # a lengthened axle bears on at least this much of its bearing plate
UP = np.array([0.0, 0.0, 1.0])
POST_SPACING_MM = 50.0  # a horizontal plate's two posts at least this far apart
RUBBER_FOOT = "FOOT-12x6"  # under the base's corners when posts' nuts are below it
FRAME_PARTS = (TieRod, Nut, Washer, BasePlate, BearingPlate, RubberFoot)  # the parts a plan adds (and replaces)
FRAMING = {c.KIND for c in FRAME_PARTS} | {"body_plate"}  # the instance kinds the frame makes or reshapes


def _bracket_fitting(pid: str) -> bool:
    """A mitre bracket's washer or collar (``<limb>/mitre_bracket/...``): the frame planner's too."""
    return pid.split("/")[1:2] == ["mitre_bracket"] and pid.count("/") == 2


def is_frame_part(p: Any) -> bool:
    """Whether a part is one the frame planner adds (the nuts and washers of an idler's stud are its limb's)."""
    return (isinstance(p, FRAME_PARTS) and (p.limb is None or isinstance(p, BearingPlate))) or \
        (isinstance(p, (Collar, Spacer)) and _bracket_fitting(p.id))


def is_frame_instance(inst: Any) -> bool:
    """Whether an instance is one of the frame planner's parts (see :func:`is_frame_part`)."""
    return (inst.kind in FRAMING - {"body_plate"} and (inst.limb is None or inst.kind == "bearing_plate")) or \
        (inst.kind in ("collar", "spacer") and _bracket_fitting(inst.id))


def bracket_fittings(mech: Mechanism, cat: Any, bracket: BearingPlate) -> list[Any]:
    """What holds a mitre pair's output axle along its length at its bracket: the output gear's hub (its set
    screw) against a spacer washer on the bracket's near face, and a collar on its far face."""
    axle = mech.part(bracket.axles[0])
    bevel = next(mech.parts_of(BevelPair, bracket.limb))
    d = float(axle.diameter_mm)
    z0, z1 = (float(v) for v in bracket.z_mm)
    common = {"limb": bracket.limb, "module": None, "carrier": "body", "axle": axle.id,
              "position_mm": bevel.position_mm}
    out: list[Any] = []
    washer = fastener(cat, "spacer_washer", d)
    if washer is not None:
        out.append(Spacer(id=f"{bracket.id}/washer", catalog_id=washer.id, diameter_mm=d,
                          outer_mm=washer.head_diameter_mm, z_mm=(z0 - float(washer.length_mm), z0), **common))
    collar = bracket_collar(cat, d)
    if collar is not None:
        out.append(Collar(id=f"{bracket.id}/collar", catalog_id=collar.id, quantity=1,
                          z_mm=(z1, z1 + float(collar.width_mm)), **common))
    return out


def _bracket_site(mech: Mechanism, cat: Any, g: str) -> tuple[BevelPair, np.ndarray, float] | None:
    """Limb ``g``'s mitre pair, where its output axle is (body coordinates, in the limb's plane) and where a
    bracket's near face goes along the limb's normal (:func:`bracket_z`); None for a limb without a placed pair."""
    bevel = next(mech.parts_of(BevelPair, g), None)
    if bevel is None or bevel.position_mm is None or bevel.shaft_z_mm is None:
        return None
    lb = mech.limb(g)
    pt = np.asarray(lb.origin_mm, dtype=float) + float(bevel.position_mm[0]) * np.asarray(lb.e1) \
        + float(bevel.position_mm[1]) * np.asarray(lb.e2)
    return bevel, pt, bracket_z(cat.get(bevel.catalog_id), float(bevel.shaft_z_mm))


def _bracket(mech: Mechanism, cat: Any, g: str, zb: float, axle: str, also: tuple[str, ...] = ()
             ) -> tuple[BearingPlate, list[Any]]:
    """Limb ``g``'s mitre bracket from ``zb`` along its normal, carrying ``axle`` (and the body axles ``also``
    reaching down into it), and its washer and collar on ``axle``."""
    plate = BearingPlate(id=f"{g}/mitre_bracket", limb=g, module=None, carrier="body",
                         z_mm=(zb, zb + float(mech.sheet.thickness_mm)), axles=(axle,) + also, crank=False)
    return plate, bracket_fittings(mech, cat, plate)


@dataclass(frozen=True)
class FramePlan:
    """What the frame planner did.

    Attributes:
        status: ``joined`` (every plate of the group on the rods, standing), ``partial`` (some plates or the
            stand missing: ``notes`` say why) or ``none`` (no two parallel body plates).
        rods: The tie rods' ids (a horizontal plate's posts are in ``posts``).
        plates: Limbs whose body plates are on the rods.
        unjoined: Limbs whose body plates are not part of the frame (not parallel to it).
        feet: Limbs whose body plates stand on the base.
        notes: Why something is missing.
        bearings: Body axles that turn in a second plate (a bearing plate) as well as their body plate.
        single: Body axles with their body plate as their only bearing.
        bushed: Axles that turn in a bushing glued into the plate that carries them, a body plate (no bearing
            plate reaches them) or a link plate (:func:`bush_single_bearings`).
        posts: Limbs whose horizontal body plates (a transverse limb's) stand on two posts from the base.
        braced: Limbs whose upright body plate and bearing plate (a coronal arm's, each on a foot of its own)
            are joined by two tie rods across the stack between them (:func:`_plan_braces`).
    """

    status: str
    rods: tuple[str, ...]
    plates: tuple[str, ...]
    unjoined: tuple[str, ...]
    feet: tuple[str, ...]
    notes: tuple[str, ...]
    bearings: tuple[str, ...] = ()
    single: tuple[str, ...] = ()
    posts: tuple[str, ...] = ()
    bushed: tuple[str, ...] = ()
    braced: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the report and the build figures."""
        return {"status": self.status, "rods": list(self.rods), "plates": list(self.plates),
                "unjoined": list(self.unjoined), "feet": list(self.feet), "notes": list(self.notes),
                "bearings": list(self.bearings), "single": list(self.single), "posts": list(self.posts),
                "bushed": list(self.bushed), "braced": list(self.braced)}


def _hull2(p: np.ndarray) -> np.ndarray:
    """Convex hull of 2D points (counter-clockwise), tolerant of degenerate sets."""
    from scipy.spatial import ConvexHull, QhullError

    if len(p) < 3:
        return p
    try:
        return p[ConvexHull(p).vertices]
    except QhullError:
        return p


class _Raster:
    """A grid over the frame's projection plane (a along ``ea``, b up) for filling convex polygons."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, res: float = RASTER_MM):
        self.lo, self.res = lo, res
        self.shape = (math.ceil((hi[1] - lo[1]) / res) + 1, math.ceil((hi[0] - lo[0]) / res) + 1)

    def fill(self, polys: list[np.ndarray]) -> np.ndarray:
        from PIL import Image, ImageDraw

        img = Image.new("1", (self.shape[1], self.shape[0]), 0)
        draw = ImageDraw.Draw(img)
        for p in polys:
            q = (p - self.lo) / self.res
            if len(q) >= 3:
                draw.polygon(q.ravel().tolist(), fill=1, outline=1)
            else:
                draw.point(q.ravel().tolist(), fill=1)
        return np.asarray(img, dtype=bool)

    def free_distance(self, occupied: np.ndarray) -> np.ndarray:
        """Distance (mm) from every cell to the nearest occupied one."""
        from scipy.ndimage import distance_transform_edt

        if not occupied.any():
            return np.full(occupied.shape, np.inf)
        return distance_transform_edt(~occupied) * self.res

    def cell(self, ab: np.ndarray) -> tuple[int, int]:
        q = np.round((np.asarray(ab) - self.lo) / self.res).astype(int)
        return int(q[1]), int(q[0])


def _circle(c: np.ndarray, r: float, n: int = 24) -> np.ndarray:
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], axis=1)


def _poly_distance(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to a convex counter-clockwise polygon (0 inside)."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    ap = pts[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nkj,kj->nk", ap, ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-12), 0, 1)
    d = np.linalg.norm(ap - t[..., None] * ab[None], axis=2).min(axis=1)
    cross = ab[None, :, 0] * ap[..., 1] - ab[None, :, 1] * ap[..., 0]
    inside = (cross >= 0).all(axis=1)
    return np.where(inside, 0.0, d)


def plan_frame(mech: Mechanism, fab: Fabrication, instances: list, manifolds: list,
               clearance_mm: float | None = None) -> tuple[Mechanism, FramePlan]:
    """Add tie rods, their nuts and washers, and the stand's base to the mechanism.

    Args:
        mech: The mechanism without a frame (a frame already in it is replaced).
        fab: Fabrication settings (plate margin, clearances).
        instances: Its parts (:func:`cadgen.cad.part_instances`) at the sampled crank angles.
        manifolds: Their meshes (:func:`cadgen.collide.part_manifolds`), in the same order.
        clearance_mm: Room kept between the frame and every part that moves (default: the mechanism's,
            ``layout.clearance_mm``).

    Returns:
        The mechanism with the frame's parts, and what the planner did.
    """
    if clearance_mm is None:
        clearance_mm = float(mech.layout.clearance_mm)
    cat = load_catalog(fab.catalog)
    mech = mech.replace(parts=tuple(p for p in mech.parts if not is_frame_part(p)))
    T = float(mech.sheet.thickness_mm)
    axis = np.asarray(mech.crank.axis, dtype=float)
    axis /= np.linalg.norm(axis)
    notes: list[str] = []
    group = [lb.name for lb in mech.limbs if abs(float(np.asarray(lb.normal, dtype=float) @ axis)) > 0.999]
    unjoined = tuple(lb.name for lb in mech.limbs if lb.name not in group)
    if abs(float(axis @ UP)) > 1e-6:
        return mech, FramePlan("none", (), (), unjoined, (), tuple(notes + ["the crank's axis is not horizontal"]))
    ea = np.cross(axis, UP)
    ea /= np.linalg.norm(ea)

    # Every part's convex outline in (a, b) and its extent s along the axis, at every sampled angle. A part
    # turning about the axis (every part of a limb in a plane across it) projects to its own outline
    # turned: hulled once in its own frame. Others are hulled at each angle.
    from scipy.spatial import ConvexHull, QhullError

    verts: dict[int, np.ndarray] = {}
    flat: dict[int, np.ndarray] = {}
    polys: list[tuple[Any, np.ndarray, float, float]] = []
    plates: dict[str, tuple[np.ndarray, float, float]] = {}
    basis = np.stack([ea, UP])
    for inst, man in zip(instances, manifolds):
        if is_frame_instance(inst):
            continue  # an earlier plan's frame (a framed mechanism read back) is planned again
        key = id(man)
        if key not in verts:
            v = np.asarray(man.to_mesh().vert_properties, dtype=float)[:, :3]
            try:
                verts[key] = v[ConvexHull(v).vertices]
            except QhullError:  # a flat or degenerate mesh: all its points
                verts[key] = v
            flat[key] = _hull2(verts[key][:, :2])
        h = verts[key]
        z_lo, z_hi = float(h[:, 2].min()), float(h[:, 2].max())
        mats = inst.matrices[::-(-len(inst.matrices) // MAX_PLAN_POSES)]
        across = np.abs(mats[:, :3, 2] @ axis) > 1 - 1e-9
        for k, m in enumerate(mats):
            if across[k]:
                ab = flat[key] @ (basis @ m[:3, :2]).T + basis @ m[:3, 3]
                zs = float(m[:3, 3] @ axis) + np.array([z_lo, z_hi]) * float(m[:3, 2] @ axis)
                s0, s1 = float(zs.min()), float(zs.max())
            else:
                world = h @ m[:3, :3].T + m[:3, 3]
                ab = _hull2(world @ basis.T)
                s0, s1 = float((world @ axis).min()), float((world @ axis).max())
            if inst.kind == "body_plate" and k == 0:
                plates[inst.limb] = (ab, s0, s1)
            polys.append((inst, ab, s0, s1))
    group = [g for g in group if g in plates]
    all_pts = np.concatenate([p for _, p, _, _ in polys])
    floor = float(all_pts[:, 1].min()) - FLOOR_GAP_MM
    lo = all_pts.min(axis=0) - 40.0
    hi = all_pts.max(axis=0) + 40.0
    lo[1] = floor - 2 * T - 5.0
    ras = _Raster(lo, hi)
    studs = {p.id for p in mech.parts_of(Stud)}
    margin = float(fab.plate_margin_mm)
    washer = cat.get(ROD_WASHER)
    nut = cat.get(ROD_NUT)
    rod_d = float(nut.diameter_mm)
    stack = washer.length_mm + WASHER_GAP_MM + nut.length_mm
    need_rod = washer.head_diameter_mm / 2 + clearance_mm + SWEEP_ALLOWANCE_MM

    def free_in(s0: float, s1: float, skip: tuple[str, ...] = ("body_plate", "axle", "stud"),
                but: str | set[str] | None = None, eps: float = 0.01) -> np.ndarray:
        """Distance to the nearest part reaching into the span (s0, s1) along the axis, over the turn; parts of
        the ``skip`` kinds (by default the plates and the shafts and idlers' studs through their holes and
        slots) and ``but`` left out."""
        # A stud's washers and nuts are one solid from its lower nut to its upper one: where studs are left out
        # (a plate's own layer, which they pass through in its slot), so are they.
        mine = [p for inst, p, a0, a1 in polys
                if inst.kind not in skip and not ("stud" in skip and inst.axle in studs)
                and inst.id not in ({but} if isinstance(but, str) else but or ())
                and a1 > s0 + eps and a0 < s1 - eps]
        return ras.free_distance(ras.fill(mine))

    # Bushings glued into a body plate (a framed mechanism planned again has them) are part of the plate there.
    in_plates = {q.id for q in mech.parts_of(Spacer) if q.in_plate}

    def layer_free(limb: str) -> np.ndarray:
        """Distance to the nearest part in a plate's own layer (shafts through its holes, and bushings and the
        bond pins of a fixed root bone's plate glued in them, excepted)."""
        bonds = {q.id for q in mech.parts_of(Pin) if q.fit == "bond" and f"{limb}/body_plate" in q.joins}
        return free_in(plates[limb][1], plates[limb][2], but=in_plates | bonds)

    def fits_layer(limb: str, free: np.ndarray, extra: np.ndarray) -> bool:
        """True when the plate grown to the hull of itself and ``extra`` clears its layer's parts."""
        grown = _hull2(np.concatenate([plates[limb][0], extra]))
        mask = ras.fill([grown])
        return bool(free[mask].min() >= clearance_mm) if mask.any() else True

    rods: list[TieRod] = []
    fittings: list[Any] = []
    joined: tuple[str, ...] = ()
    free_of = {g: layer_free(g) for g in group}

    # Bearing plates: beyond the inner end of each limb's stack, a second plate for every body axle that can
    # reach it clear of the parts it would pass (and for the crank shaft), so those axles turn in two plates.
    crank_ab = np.array([np.asarray(mech.crank.position_mm) @ ea, np.asarray(mech.crank.position_mm) @ UP])
    bearings: list[BearingPlate] = []
    lengthened: dict[str, tuple[float, float]] = {}
    unbraced = mech  # without bearing plates: what stays if no tie rods can hold them
    where: dict[str, list[float]] = {}  # limb -> its bearing plate's span along the axis
    for g in group:
        lb = mech.limb(g)
        o, nrm = np.asarray(lb.origin_mm, dtype=float), np.asarray(lb.normal, dtype=float)
        # The stack's parts, not its axles: an axle lengthened by an earlier plan must not move the plate.
        zs = [z for q in mech.parts if q.limb == g and q.z_mm is not None and not isinstance(q, Axle) for z in q.z_mm]
        zb1 = min(zs + [0.0]) - bearing_gap(mech)
        where[g] = sorted((float(o @ axis + float(nrm @ axis) * (zb1 - T)), float(o @ axis + float(nrm @ axis) * zb1)))
    # Two bearing plates too close for a washer and nut between them (the legs' at the midline) are moved
    # to meet: one laminate, clamped by the nuts on its outer faces.
    order_s = sorted(where, key=lambda g: where[g][0])
    laminate: dict[str, str] = {}
    for g0, g1 in zip(order_s, order_s[1:]):
        if where[g1][0] - where[g0][1] < 2 * stack + 1.0 and g0 not in laminate:
            mid = (where[g0][1] + where[g1][0]) / 2
            where[g0], where[g1] = [mid - T, mid], [mid, mid + T]
            laminate[g0], laminate[g1] = g1, g0
    for g in group:
        lb = mech.limb(g)
        o, e1, e2, nrm = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2, lb.normal))
        sgn = float(nrm @ axis)
        sb = where[g]
        zb0, zb1 = sorted(((sb[0] - float(o @ axis)) * sgn, (sb[1] - float(o @ axis)) * sgn))
        kept: list[tuple[Axle, np.ndarray, list[float]]] = []
        for ax in mech.parts_of(Axle, g):
            if ax.carrier != "body" or ax.position_mm is None or ax.z_mm is None:
                continue
            pt = o + float(ax.position_mm[0]) * e1 + float(ax.position_mm[1]) * e2
            ab = np.array([pt @ ea, pt @ UP])
            ends = sorted((float(o @ axis + sgn * zb0), float(o @ axis + sgn * float(ax.z_mm[0]))))
            free = free_in(ends[0], ends[1], skip=("body_plate",), but=ax.id)
            if free[ras.cell(ab)] >= float(ax.diameter_mm) / 2 + clearance_mm + SWEEP_ALLOWANCE_MM:
                kept.append((ax, ab, ends))
        if not kept:
            notes.append(f"{g}: no body axle can reach a second bearing plate clear of its parts")
            continue
        free_b = free_in(sb[0], sb[1])
        hull = _hull2(np.concatenate([_circle(ab, margin) for _, ab, _ in kept] + [_circle(crank_ab, margin)]))
        mask = ras.fill([hull])
        if mask.any() and free_b[mask].min() < clearance_mm:
            notes.append(f"{g}: no room for a second bearing plate beyond its stack")
            continue
        pid = f"{g}/bearing_plate"
        plates[pid] = (hull, sb[0], sb[1])
        free_of[pid] = free_b
        bearings.append(BearingPlate(id=pid, limb=g, module=None, carrier="body", z_mm=(zb0, zb1),
                                     axles=tuple(ax.id for ax, _, _ in kept),
                                     against=f"{laminate[g]}/bearing_plate" if g in laminate else None))
        for ax, ab, ends in kept:
            # Through the plate; in a laminate, to just inside its far face (the partner plate is beyond).
            # The inset is the clearance (at least AXLE_END_INSET_MM), leaving at least MIN_BEARING_MM of plate.
            inset = min(max(AXLE_END_INSET_MM, clearance_mm), T - MIN_BEARING_MM) if g in laminate else 0.0
            lengthened[ax.id] = (zb0 + inset, float(ax.z_mm[1]))
            # The lengthened rod is in the way of the tie rods too.
            polys.append((ax, _circle(ab, float(ax.diameter_mm) / 2, 16), ends[0], ends[1]))
    # A laminate's partner that found no axle to carry: the other plate stands alone.
    ids = {b.id for b in bearings}
    bearings = [replace(b, against=None) if b.against not in ids else b for b in bearings]
    for aid, z in lengthened.items():
        mech = mech.replace_part(replace(mech.part(aid), z_mm=(float(z[0]), float(z[1]))))
    mech = mech.replace(parts=mech.parts + tuple(bearings))
    # A body axle that reaches no bearing plate gets a bushing: a sleeve of tube stock glued into its body plate,
    # standing out of the face on the side of its free end, with the collar there moved out past it.
    bushed: list[str] = []
    for g in group:
        lb = mech.limb(g)
        o, e1, e2, nrm = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2, lb.normal))
        sgn = float(nrm @ axis)
        for ax in mech.parts_of(Axle, g):
            if ax.carrier != "body" or ax.id in lengthened or ax.position_mm is None or ax.z_mm is None:
                continue
            pt = o + float(ax.position_mm[0]) * e1 + float(ax.position_mm[1]) * e2
            ab = np.array([pt @ ea, pt @ UP])

            def span(z0: float, z1: float) -> tuple[float, float]:
                w0, w1 = float(o @ axis) + sgn * z0, float(o @ axis) + sgn * z1
                return min(w0, w1), max(w0, w1)

            def clear(z0: float, z1: float, r: float, own: set[str]) -> bool:
                return bool(free_in(*span(z0, z1), skip=("body_plate",), but=own)[ras.cell(ab)]
                            >= r + clearance_mm + SWEEP_ALLOWANCE_MM)

            done = _bushing(mech, cat, ax, T, clear)
            if done is None:
                continue
            mech, parts = done
            bushed.append(ax.id)
            for q in parts:  # the rod planning keeps clear of the moved collar and the sleeve
                polys.append((q, _circle(ab, _outer_radius(cat, q), 16), *span(*q.z_mm)))
    frame_plates = [f"{g}/body_plate" for g in group] + [b.id for b in bearings]
    plates.update({f"{g}/body_plate": plates[g] for g in group})
    free_of.update({f"{g}/body_plate": free_of[g] for g in group})
    if len(group) >= 2:
        s_lo = min(plates[g][1] for g in frame_plates) - stack - 1.0
        s_hi = max(plates[g][2] for g in frame_plates) + stack + 1.0
        rod_free = free_in(s_lo, s_hi, skip=("body_plate",), eps=0.0)
        # Candidate centres every 2 mm where the washers clear everything the rod passes.
        step = max(1, round(2.0 / ras.res))
        iy, ix = np.nonzero(rod_free[::step, ::step] >= need_rod)
        cand = np.stack([ix * step, iy * step], axis=1) * ras.res + ras.lo
        # Only near the plates: a rod far from all of them would need plates grown across the figure.
        near = np.concatenate([plates[g][0] for g in frame_plates])
        keep = ((cand >= near.min(axis=0) - 2 * margin) & (cand <= near.max(axis=0) + 2 * margin)).all(axis=1)
        cand = cand[keep]
        cost = sum(_poly_distance(cand, plates[g][0]) for g in frame_plates) if len(cand) else np.zeros(0)
        order = np.argsort(cost, kind="stable")
        chosen: list[np.ndarray] = []
        tried = 0
        for idx in order:
            c = cand[idx]
            if any(np.linalg.norm(c - q) < ROD_SPACING_MM for q in chosen):
                continue
            if np.linalg.norm(c - crank_ab) < ROD_SPACING_MM / 2:
                continue
            tried += 1
            if tried > 400:
                break
            circ = _circle(c, margin)
            if all(fits_layer(g, free_of[g], np.concatenate([circ] + [_circle(q, margin) for q in chosen]))
                   for g in frame_plates):
                chosen.append(c)
                if len(chosen) == 2:
                    break
        if len(chosen) < 2:
            notes.append(f"room for {len(chosen)} of 2 tie rods: the body plates are not joined")
            # Nothing would hold the bearing plates; the bushings planned with them go too (the mechanism is
            # the one before both), and are planned again on the bare plates (bush_single_bearings).
            mech, bearings, lengthened = unbraced, [], {}
            bushed.clear()
        else:
            joined = tuple(group)
            # A washer and nut outside each face (low faces below, high faces above), but not between two
            # plates whose faces touch.
            lows = [plates[g][1] for g in frame_plates]
            highs = [plates[g][2] for g in frame_plates]
            faces = sorted([(f, -1) for f in lows if not any(abs(f - h) < 0.01 for h in highs)]
                           + [(f, 1) for f in highs if not any(abs(f - lo_) < 0.01 for lo_ in lows)])
            for k, c in enumerate(chosen):
                rid = f"frame/rod_{k + 1}"
                start = c[0] * ea + c[1] * UP + s_lo * axis
                length = s_hi - s_lo
                rel = [(f - s_lo, sd) for f, sd in faces]
                rods.append(TieRod(id=rid, limb=None, module=None, carrier="body", catalog_id=_stock(cat, rod_d),
                                   start_mm=tuple(float(v) for v in start), axis=tuple(float(v) for v in axis),
                                   length_mm=float(length), diameter_mm=rod_d, plates=tuple(frame_plates),
                                   faces_mm=tuple(float(f) for f, _ in rel)))
                fittings += _rod_fittings(rid, rel, washer, nut)

    # The stand: the outermost plates that can reach the floor in their own layer grow a foot each.
    base: list[BasePlate] = []
    feet: list[str] = []
    posts: dict[str, list[tuple[float, float]]] = {}
    braced: list[str] = []  # coronal limbs whose two standing plates are tied to each other
    side_feet: dict[str, tuple[float, float]] = {}  # an upright plate's (a limb's body plate, a bracket) foot span
    layers: dict[str, tuple[float, float]] = {}  # and where it lies along the base's x
    brackets: dict[str, tuple[float, str]] = {}  # limb -> (the bracket's bottom along its normal, output axle)
    level_bearings: dict[str, tuple] = {}  # limb -> (bearing plate's heights along its normal, axles, lengthened)
    bracket_parts: list[BearingPlate] = []
    rod_ab = [np.array([np.asarray(r.start_mm) @ ea, np.asarray(r.start_mm) @ UP]) for r in rods]
    extra = [_circle(c, margin) for c in rod_ab]
    if group:
        a_all = all_pts[:, 0]
        # One foot span for all: under the middle of the frame's plates, inside the figure's footprint.
        span = np.concatenate([plates[g][0][:, 0] for g in group])
        a_c = float(np.clip((span.min() + span.max()) / 2, a_all.min() + FOOT_WIDTH_MM / 2,
                            a_all.max() - FOOT_WIDTH_MM / 2))
        foot = _foot(a_c, floor)
        ordered = sorted(group, key=lambda g: plates[g][1])
        for side in (ordered, ordered[::-1]):
            for g in side:
                if g in feet:
                    break
                hull = plates[g][0]
                if fits_layer(g, free_of[g], np.concatenate(extra + [foot])) and \
                        _fits_sheet(np.concatenate([hull, foot] + extra), mech, cat):
                    feet.append(g)
                    break
        if not rods:
            # Nothing joins the plates: every one that can reach the floor stands on it (a plate that cannot is
            # left hanging on its shafts, and the check says so).
            for g in ordered:
                if g not in feet and fits_layer(g, free_of[g], foot) and \
                        _fits_sheet(np.concatenate([plates[g][0], foot]), mech, cat):
                    feet.append(g)
        if not feet:
            notes.append("no body plate can reach the floor clear of the parts in its layer: no stand")
        else:
            a_lo = float(a_all.min()) - BASE_MARGIN_MM
            a_hi = float(a_all.max()) + BASE_MARGIN_MM
            s0 = min(plates[g][1] for g in group) - BASE_MARGIN_MM
            s1 = max(plates[g][2] for g in group) + BASE_MARGIN_MM
            # A horizontal body plate (a transverse limb's) stands on two posts from the base: threaded rods
            # clamped by a washer and nut on each face of the base and of the plate. The frame's own pieces
            # are obstacles too: its plates (grown for the rods and feet) and its rods with their nuts.
            level = [g for g in unjoined if abs(float(np.asarray(mech.limb(g).normal, dtype=float) @ UP)) > 0.999]
            blocks = []
            if level:
                for pid in frame_plates:
                    pts = np.concatenate([plates[pid][0]] + extra + ([foot] if pid.split("/")[0] in feet else []))
                    blocks.append((np.array([[pts[:, 0].min(), plates[pid][1]], [pts[:, 0].max(), plates[pid][1]],
                                             [pts[:, 0].max(), plates[pid][2]], [pts[:, 0].min(), plates[pid][2]]]),
                                   float(pts[:, 1].min()), float(pts[:, 1].max())))
                for r in rods:
                    c0 = np.asarray(r.start_mm, dtype=float)
                    a, b, w = float(c0 @ ea), float(c0 @ UP), washer.head_diameter_mm / 2
                    y0, y1 = float(c0 @ axis), float(c0 @ axis) + float(r.length_mm)
                    blocks.append((np.array([[a - w, y0], [a + w, y0], [a + w, y1], [a - w, y1]]), b - w, b + w))
            # A vertical body plate across the body (a coronal limb's, in front of the legs) grows its own foot
            # down to the base, its tabs in slots across the base's other slots.
            upright = [g for g in unjoined if abs(float(np.asarray(mech.limb(g).normal, dtype=float) @ ea)) > 0.999]
            # Every part's placed hull vertices at the sampled angles, once for all the feet and posts planned.
            worlds = _sampled_worlds(instances, manifolds, verts) if upright or level else []
            uprights: dict[str, tuple] = {}  # limb -> its standing bearing plate, as _plan_upright_bearing gives it
            for g in upright:
                span, why = _plan_side_foot(mech, g, worlds, floor, T, clearance_mm, ea, axis, cat)
                if why:
                    notes.append(f"{g}: {why}")
                else:
                    side_feet[g] = span
                    layers[g] = _layer_along(mech, g, ea, T)
                    xa, xb = layers[g]
                    a_lo, a_hi = min(a_lo, xa - BASE_MARGIN_MM), max(a_hi, xb + BASE_MARGIN_MM)
                    s0, s1 = min(s0, span[0] - BASE_MARGIN_MM), max(s1, span[1] + BASE_MARGIN_MM)
                    # Its body axles' second bearing: a plate beyond the stack's inner end on a foot of its own.
                    got, why = _plan_upright_bearing(mech, cat, g, worlds, floor, T, clearance_mm, ea, axis, margin)
                    if why:
                        notes.append(f"{g}: {why}")
                    else:
                        plate, bspan, layer, longer, outline = got
                        uprights[g] = (plate, bspan, layer, longer, outline)
                        bracket_parts.append(plate)
                        side_feet[plate.id], layers[plate.id] = bspan, layer
                        for aid, z in longer.items():
                            mech = mech.replace_part(replace(mech.part(aid), z_mm=z))
                            lengthened[aid] = z
                        a_lo, a_hi = min(a_lo, layer[0] - BASE_MARGIN_MM), max(a_hi, layer[1] + BASE_MARGIN_MM)
                        s0, s1 = min(s0, bspan[0] - BASE_MARGIN_MM), max(s1, bspan[1] + BASE_MARGIN_MM)
                # Its mitre pair's output axle runs forward from the crank shaft to this plate: a bracket standing
                # on the base just past the output gear's hub is its second bearing (and holds it along its length),
                # whether or not the plate found a foot (23_15 with an upper arm frozen: it did not).
                site = _bracket_site(mech, cat, g)
                if site is None:
                    continue
                bevel, pt, zb = site
                lb = mech.limb(g)
                o, nrm = np.asarray(lb.origin_mm, dtype=float), np.asarray(lb.normal, dtype=float)
                x0 = float((o + zb * nrm) @ ea)
                layer = (min(x0, x0 + T * float(nrm @ ea)), max(x0, x0 + T * float(nrm @ ea)))
                bid = f"{g}/mitre_bracket"
                bspan, why = _plan_side_foot(mech, g, worlds, floor, T, clearance_mm, ea, axis, cat, layer,
                                             _circle(np.array([pt @ axis, pt @ UP]), margin), 4 * TAB_WIDTH_MM,
                                             "its mitre bracket")
                if why:
                    notes.append(f"{g}: {why} (the mitre pair's output axle keeps one bearing)")
                    continue
                side_feet[bid], layers[bid] = bspan, layer
                plate, held_by = _bracket(mech, cat, g, zb, bevel.axle)
                bracket_parts.append(plate)
                fittings += held_by
                a_lo, a_hi = min(a_lo, layer[0] - BASE_MARGIN_MM), max(a_hi, layer[1] + BASE_MARGIN_MM)
                s0, s1 = min(s0, bspan[0] - BASE_MARGIN_MM), max(s1, bspan[1] + BASE_MARGIN_MM)
            # Each coronal arm's body plate and bearing plate, each on its foot, are tied to each other across
            # the stack between them: a pair of parallel plates joined by rods stands square, where two
            # uprights glued in 3 mm slots alone would sway front to back.
            if uprights:
                fixed = _frame_obstacles(frame_plates, plates, extra, foot, feet, rods, washer, ea, axis)
                for g, (plate, bspan, layer, _, outline) in uprights.items():
                    if g not in side_feet:
                        continue
                    others = [q for q in bracket_parts if q.id != plate.id]
                    got, why = _plan_braces(mech, g, worlds, fixed + _upright_obstacles(
                        mech, others, uprights, side_feet, layers, margin, floor, ea, axis, g), floor,
                        clearance_mm, ea, axis, margin, cat, (layers[g], side_feet[g]), (layer, bspan, outline),
                        washer, nut, rod_d, stack)
                    if why:
                        notes.append(f"{g}: {why}")
                        continue
                    braced.append(g)
                    for r, held in got:
                        rods.append(r)
                        fittings += held
                        c0 = np.asarray(r.start_mm, dtype=float)
                        fixed.append((_circle(np.array([c0 @ axis, c0 @ UP]), washer.head_diameter_mm / 2),
                                      *sorted((float(c0 @ ea), float(c0 @ ea) + float(r.length_mm))), False))
            if level:
                plan = np.stack([ea, axis])
                plan_views = []
                for inst, world in worlds:
                    plan_views.append((inst, _hull2(world @ plan.T), float(world[:, 2].min()), float(world[:, 2].max())))
                for g in level:
                    lb = mech.limb(g)
                    site = _bracket_site(mech, cat, g)
                    bracket = None
                    if site is not None:
                        bevel, pt, zb = site
                        o = np.asarray(lb.origin_mm, dtype=float)
                        bracket = (np.array([pt @ ea, pt @ axis]), float(o @ UP) + zb, float(o @ UP) + zb + T,
                                   bevel.axle)
                    # Its body axles' second bearing: a plate below the stack on the same posts.
                    second, why_b = _level_bearing(mech, cat, g, plan_views, T, clearance_mm)
                    if why_b:
                        notes.append(f"{g}: {why_b}")
                    bearing = None
                    if second is not None and second[4] and bracket is not None:
                        # The bracket carries the body axles too: its outline reaches round them.
                        bracket = (np.concatenate([np.atleast_2d(bracket[0])] + [xy[None] for _, xy in second[2]]),
                                   *bracket[1:])
                    elif second is not None and not second[4]:
                        o = np.asarray(lb.origin_mm, dtype=float)
                        pz_ = float(o @ UP)
                        bearing = ([xy for _, xy in second[2]], pz_ + second[0], pz_ + second[1],
                                   {aid for aid, _ in second[2]}, [(xy, float(mech.part(aid).diameter_mm) / 2)
                                                                   for aid, xy in second[2] if aid in second[3]])
                    sites, why, held, held_b = _plan_posts(mech, g, plan_views, blocks, floor, T, clearance_mm,
                                                           margin, need_rod, stack, bracket, bearing)
                    if why:
                        notes.append(f"{g}: {why}")
                        continue
                    posts[g] = sites
                    if second is not None and (held_b or (second[4] and held)):
                        level_bearings[g] = second
                    elif second is not None:
                        notes.append(f"{g}: no room on the posts for a second bearing plate (its body axles keep one)")
                    if bracket is not None and held:
                        brackets[g] = (bracket[1] - float(np.asarray(lb.origin_mm, dtype=float) @ UP), bevel.axle)
                    elif bracket is not None:
                        notes.append(f"{g}: no room for a bracket holding the mitre pair's output axle on the posts")
                    for a, sv in sites:
                        a_lo, a_hi = min(a_lo, a - BASE_MARGIN_MM), max(a_hi, a + BASE_MARGIN_MM)
                        s0, s1 = min(s0, sv - BASE_MARGIN_MM), max(s1, sv + BASE_MARGIN_MM)
            f0, f1 = a_c - FOOT_WIDTH_MM / 2, a_c + FOOT_WIDTH_MM / 2
            slots = []
            c = fab.clearance_mm / 2
            for g in feet:
                for t0, t1 in _tabs((f0, f1)):
                    slots.append((t0 - a_lo - c, plates[g][1] - s0 - c, t1 - a_lo + c, plates[g][2] - s0 + c))
            for g, (y0, y1) in side_feet.items():
                xa, xb = layers[g]
                for t0, t1 in _tabs((y0, y1)):
                    slots.append((xa - a_lo - c, t0 - s0 - c, xb - a_lo + c, t1 - s0 + c))
            corner = a_lo * ea + s0 * axis + (floor - T) * UP
            holes = []
            for g, sites in posts.items():
                lb = mech.limb(g)
                pz = float(np.asarray(lb.origin_mm, dtype=float) @ UP)
                # Rod from just below the base's lower nut to just above the plate's upper one.
                z_lo, z_hi = floor - T - stack - 0.5, pz + T + stack + 0.5
                faces = [(floor - T - z_lo, -1), (floor - z_lo, 1), (pz - z_lo, -1), (pz + T - z_lo, 1)]
                held: tuple[str, ...] = ()
                if g in brackets:
                    # The mitre bracket on the same posts, clamped like the plate, just above the output gear.
                    zb, axle_id = brackets[g]
                    also = tuple(aid for aid, _ in level_bearings[g][2] if aid != axle_id) \
                        if g in level_bearings and level_bearings[g][4] else ()
                    plate, held_by = _bracket(mech, cat, g, zb, axle_id, also)
                    bracket_parts.append(plate)
                    fittings += held_by
                    faces[2:2] = [(pz + zb - z_lo, -1), (pz + zb + T - z_lo, 1)]
                    held = (plate.id,)
                if g in level_bearings:
                    # The body axles' second bearing on the same posts, clamped like the plate (or the bracket).
                    zb0, zb1, kept, longer, merged = level_bearings[g]
                    if not merged:
                        plate = BearingPlate(id=f"{g}/bearing_plate", limb=g, module=None, carrier="body",
                                             z_mm=(zb0, zb1), axles=tuple(aid for aid, _ in kept), crank=False)
                        bracket_parts.append(plate)
                        faces = sorted(faces + [(pz + zb0 - z_lo, -1), (pz + zb1 - z_lo, 1)])
                        held = held + (plate.id,)
                    for aid, z in longer.items():
                        mech = mech.replace_part(replace(mech.part(aid), z_mm=z))
                        lengthened[aid] = z
                for k, (a, sv) in enumerate(sites):
                    rid = f"frame/{g}_post_{k + 1}"
                    start = a * ea + sv * axis + z_lo * UP
                    rods.append(TieRod(id=rid, limb=None, module=None, carrier="body", catalog_id=_stock(cat, rod_d),
                                       start_mm=tuple(float(v) for v in start), axis=tuple(float(v) for v in UP),
                                       length_mm=float(z_hi - z_lo), diameter_mm=rod_d,
                                       plates=(f"{g}/body_plate",) + held + ("frame/base",),
                                       faces_mm=tuple(float(f) for f, _ in faces)))
                    fittings += _rod_fittings(rid, faces, washer, nut)
                    holes.append((float(a - a_lo), float(sv - s0), rod_d))
            base.append(BasePlate(id="frame/base", limb=None, module=None, carrier="body",
                                  corner_mm=tuple(float(v) for v in corner), x_dir=tuple(float(v) for v in ea),
                                  size_mm=(a_hi - a_lo, s1 - s0), feet=tuple(feet),
                                  foot_mm=(f0 - a_lo, f1 - a_lo), tab_mm=TAB_WIDTH_MM,
                                  slots_mm=tuple(tuple(float(v) for v in s) for s in slots),
                                  holes_mm=tuple(holes) or None,
                                  side_feet=tuple((g, float(y0 - s0), float(y1 - s0))
                                                  for g, (y0, y1) in side_feet.items()) or None))
            if posts:
                # The posts' lower nuts are under the base: it stands on rubber feet at its corners, taller.
                rf = cat.get(RUBBER_FOOT)
                inset = BASE_MARGIN_MM
                w, h = a_hi - a_lo, s1 - s0
                fittings.append(RubberFoot(id="frame/base/feet", limb=None, module=None, carrier="body",
                                           catalog_id=rf.id, plate="frame/base", diameter_mm=rf.diameter_mm,
                                           height_mm=rf.length_mm, quantity=4,
                                           at_mm=((inset, inset), (w - inset, inset), (w - inset, h - inset),
                                                  (inset, h - inset))))
                if rf.length_mm <= stack + 0.5:
                    notes.append(f"the rubber feet ({rf.length_mm:g} mm) are no taller than the posts' lower nuts")
    # The figure's head, on a spine grown up from the legs' bearing plates where they meet at the midline.
    heads, why = _plan_head(mech, bearings, plates, free_of, ras, clearance_mm, ea, axis, rods, cat)
    if why:
        notes.append(why)
    for b in bearings:
        if b.id in heads:
            mech = mech.replace_part(replace(b, head_mm=heads[b.id]))
    left = tuple(g for g in unjoined if g not in posts and g not in side_feet)
    brackets_on_feet = {g for g in side_feet if "/" in g}
    if left:
        notes.insert(0, f"body plates of {', '.join(left)} are not parallel to the frame's and are not joined to it")
    status = "none" if len(group) < 2 and not base else (
        "joined" if len(joined) == len(group) and base and not left else "partial")
    in_brackets = {a for b in bracket_parts for a in b.axles}
    single = tuple(ax.id for ax in mech.parts_of(Axle) if ax.limb is not None and ax.carrier == "body"
                   and ax.id not in lengthened and ax.id not in in_brackets and ax.id not in bushed)
    plan = FramePlan(status, tuple(r.id for r in rods if "_post_" not in r.id and "_brace_" not in r.id), joined,
                     left, tuple(feet) + tuple(g for g in side_feet if g not in brackets_on_feet), tuple(notes),
                     tuple(sorted(lengthened)), single, tuple(posts), tuple(sorted(bushed)),
                     tuple(braced))
    return mech.replace(parts=mech.parts + tuple(rods) + tuple(fittings) + tuple(base) + tuple(bracket_parts)), plan


BUSHING_OUT_MM = (5.0, 4.0, 3.0, 2.0)  # how far a bushing stands out of its plate: the longest that has room
STILL_GAP_MM = 0.5  # a bushing's collar beside a part fixed relative to its plate: a gap, no clearance


def _outer_radius(cat: Any, q: Any) -> float:
    """A collar's or a sleeve's outer radius (a collar's catalogue record, a push-on retainer's too)."""
    return float(q.outer_mm) / 2 if isinstance(q, Spacer) else float(cat.get(q.catalog_id).outer_diameter_mm) / 2


def _bushing(mech: Mechanism, cat: Any, ax: Axle, T: float, clear: Any,
             plate: tuple[str, float, float] | None = None) -> tuple[Mechanism, list[Any]] | None:
    """The mechanism with a bushing on axle ``ax`` and the parts it moved (the collar, the bushing), or None
    where it cannot have one.

    The axle's parts must all lie on one side of the plate that carries it (``plate``: its id and its faces'
    heights along the limb's normal; by default its body plate, 0..T), its free end on the other held by a
    collar over a spacer washer on the plate's face. The washer becomes a sleeve of tube stock glued into the
    plate's hole (cut to the sleeve's outside) and standing ``BUSHING_OUT_MM`` out of the face, the collar moves
    out against its end and the rod is cut longer, where ``clear(z0, z1, r, own)`` says the collar's new place
    keeps its clearance. A bushing already there (a framed mechanism planned again) is kept.
    """
    from solver.mechanism.build import AXIAL_CLEARANCE_MM, min_bushing_mm, sleeve_tube

    on = [q for q in mech.on_axle(ax.id) if q.id != ax.id and q.z_mm is not None]
    if any(isinstance(q, Spacer) and q.in_plate for q in on):
        return mech, []
    pid, p0, p1 = plate if plate is not None else (f"{ax.limb}/body_plate", 0.0, T)
    stack = [q for q in on if not isinstance(q, (Spacer, Collar)) and q.id != pid]
    eps = 1e-6
    if stack and all(float(q.z_mm[0]) >= p1 - eps for q in stack):
        below, face = True, p0
    elif stack and all(float(q.z_mm[1]) <= p0 + eps for q in stack):
        below, face = False, p1
    else:
        return None
    washer = next((q for q in on if isinstance(q, Spacer) and abs(float(q.z_mm[1 if below else 0]) - face) < eps),
                  None)
    if washer is None:
        return None
    w0, w1 = float(washer.z_mm[0]), float(washer.z_mm[1])
    collar = next((q for q in on if isinstance(q, Collar)
                   and abs(float(q.z_mm[1 if below else 0]) - (w0 if below else w1)) < eps), None)
    tube = sleeve_tube(cat, float(ax.diameter_mm))
    if collar is None or tube is None:
        return None
    width = float(collar.z_mm[1]) - float(collar.z_mm[0])
    own = {ax.id, washer.id, collar.id}
    for out in BUSHING_OUT_MM:
        if p1 - p0 + out < min_bushing_mm(tube, float(ax.diameter_mm)) - 1e-6:
            continue  # too short to hold the rod upright
        if below:
            sleeve, ring = (p0 - out, p1), (p0 - out - width, p0 - out)
            new = (ring[0] - AXIAL_CLEARANCE_MM, float(collar.z_mm[0]))
        else:
            sleeve, ring = (p0, p1 + out), (p1 + out, p1 + out + width)
            new = (float(collar.z_mm[1]), ring[1] + AXIAL_CLEARANCE_MM)
        if not clear(new[0], new[1], _outer_radius(cat, collar), own):
            continue
        bush = replace(washer, id=f"{ax.id}/bushing", catalog_id=tube.id, outer_mm=float(tube.diameter_mm),
                       z_mm=sleeve, in_plate=pid)
        moved = replace(collar, z_mm=ring)
        z0, z1 = float(ax.z_mm[0]), float(ax.z_mm[1])
        rod = replace(ax, z_mm=(min(z0, ring[0]), z1) if below else (z0, max(z1, ring[1])))
        mech = mech.replace(parts=tuple(p for p in mech.parts if p.id != washer.id) + (bush,))
        return mech.replace_part(moved).replace_part(rod), [moved, bush]
    return None


def _inner_bushing(mech: Mechanism, cat: Any, ax: Axle, plate: tuple[str, float, float], clear: Any,
                   wall_mm: float) -> tuple[Mechanism, list[Any]] | None:
    """Where no bushing has room on the free side (:func:`_bushing`), one on the stack's side: the spacer
    washer between the plate and the first part of the stack becomes a sleeve glued into the plate and
    standing out by the washer's thickness, the part turning on its end as it did on the washer. The sleeve is
    slimmer than the washer, so nothing on the stack's side moves. Plate and washer alone are seldom long
    enough to hold the rod upright (:func:`~solver.mechanism.build.min_bushing_mm`: a 3 mm plate and a 1 mm
    washer let a 5 mm rod lean 1.4 deg): the sleeve then also stands out of the plate's free face, as far as
    ``BUSHING_OUT_MM`` allows where ``clear(z0, z1, r, own)`` says it keeps its clearance (the rod cut to its
    end), or on through the rocker the rod ends on, where the rocker keeps ``wall_mm`` of wood round the
    sleeve's hole (from its pins' holes and its edge: its boss grows to it). None where no washer is there or
    the sleeve cannot be long enough."""
    from solver.mechanism.build import min_bushing_mm, sleeve_tube

    pid, p0, p1 = plate
    on = [q for q in mech.on_axle(ax.id) if q.id != ax.id and q.z_mm is not None]
    if any(isinstance(q, Spacer) and q.in_plate for q in on):
        return mech, []
    tube = sleeve_tube(cat, float(ax.diameter_mm))
    if tube is None:
        return None
    need = min_bushing_mm(tube, float(ax.diameter_mm)) - 1e-6
    eps = 1e-6
    for q in on:
        if not isinstance(q, Spacer):
            continue
        z0, z1 = float(q.z_mm[0]), float(q.z_mm[1])
        if not (abs(z0 - p1) < eps or abs(z1 - p0) < eps):
            continue
        above = abs(z0 - p1) < eps  # the washer, and the stack, above the plate: the free face is below
        sleeve = (p0, z1) if above else (z0, p1)
        rod, through = ax, None
        r = float(tube.diameter_mm) / 2
        a0, a1 = float(ax.z_mm[0]), float(ax.z_mm[1])
        if sleeve[1] - sleeve[0] < need:
            # Out of the free face by ``out``; or, where the rod ends on a part bonded to the plate (a rocker
            # under its link plate), on through that part: a laminate, the sleeve glued through both.
            tries = [((p0 - out, p0) if above else (p1, p1 + out), None) for out in BUSHING_OUT_MM]
            tries += [((float(c.z_mm[0]), p0) if above else (p1, float(c.z_mm[1])), c.id)
                      for c in (mech.get_part(e) for e in ax.ends_on or ())
                      if c is not None and c.z_mm is not None and _bonded(mech, c.id, pid)
                      and abs(float(c.z_mm[1 if above else 0]) - (p0 if above else p1)) < eps]
            for ext, via in tries:
                if sleeve[1] - sleeve[0] + ext[1] - ext[0] < need or \
                        not clear(*ext, r + (wall_mm if via else 0.0), {ax.id, q.id} | ({via} if via else set())):
                    continue
                sleeve = (ext[0], sleeve[1]) if above else (sleeve[0], ext[1])
                ends = tuple(e for e in ax.ends_on or () if e != via) or None
                rod = replace(ax, z_mm=(min(a0, ext[0]), a1) if above else (a0, max(a1, ext[1])), ends_on=ends)
                through = (via,) if via else None
                break
            else:
                return _ball_bearing(mech, cat, ax, plate, q, above, clear)
        bush = replace(q, id=f"{ax.id}/bushing", catalog_id=tube.id, outer_mm=float(tube.diameter_mm),
                       z_mm=sleeve, in_plate=pid, through=through)
        mech = mech.replace(parts=tuple(p for p in mech.parts if p.id != q.id) + (bush,)).replace_part(rod)
        return mech, [bush]
    return None


def _ball_bearing(mech: Mechanism, cat: Any, ax: Axle, plate: tuple[str, float, float], washer: Spacer,
                  above: bool, clear: Any) -> tuple[Mechanism, list[Any]] | None:
    """Where no sleeve long enough fits (:func:`_inner_bushing`), a ball bearing glued into the plate's hole
    (cut to its outside), its inner ring on the rod: no thicker than the plate, it sits in it flush with the
    stack's face, the spacer washer kept; as thick as plate and washer together, it takes the washer's place
    (its outer ring must then keep its clearance in the washer's gap). None where neither fits."""
    from solver.mechanism.build import ball_bearing

    pid, p0, p1 = plate
    b = ball_bearing(cat, float(ax.diameter_mm))
    if b is None:
        return None
    W, eps = float(b.width_mm), 1e-6
    z0, z1 = (float(v) for v in washer.z_mm)
    bush = replace(washer, id=f"{ax.id}/bushing", catalog_id=b.id, outer_mm=float(b.outer_diameter_mm),
                   in_plate=pid, through=None, z_mm=(p1 - W, p1) if above else (p0, p0 + W))
    if W <= p1 - p0 + eps:
        return mech.replace(parts=mech.parts + (bush,)), [bush]
    if abs(W - (p1 - p0) - (z1 - z0)) > eps or not clear(z0, z1, float(b.outer_diameter_mm) / 2, {ax.id, washer.id}):
        return None
    bush = replace(bush, z_mm=(p0, z1) if above else (z0, p1))
    return mech.replace(parts=tuple(p for p in mech.parts if p.id != washer.id) + (bush,)), [bush]


def _bonded(mech: Mechanism, a: str, b: str) -> bool:
    """Whether bond pins make parts ``a`` and ``b`` one."""
    return any(q.fit == "bond" and set(q.joins) == {a, b} for q in mech.parts_of(Pin))


def _placed(instances: list, manifolds: list) -> list[tuple[Any, np.ndarray, np.ndarray]]:
    """Each part with (up to 72 of) its sampled placements and its convex hull's points placed there (the same
    samples for all), for :class:`_Room`."""
    from scipy.spatial import ConvexHull, QhullError

    hulls: dict[int, np.ndarray] = {}
    n = min(len(i.matrices) for i in instances)
    idx = np.arange(0, n, -(-n // MAX_PLAN_POSES))
    out = []
    for inst, man in zip(instances, manifolds):
        key = id(man)
        if key not in hulls:
            v = np.asarray(man.to_mesh().vert_properties, dtype=float)[:, :3]
            try:
                hulls[key] = v[ConvexHull(v).vertices]
            except QhullError:
                hulls[key] = v
        mats = inst.matrices[idx]
        out.append((inst, mats, np.einsum("kij,nj->kni", mats[:, :3, :3], hulls[key]) + mats[:, None, :3, 3]))
    return out


class _Room:
    """Room round a limb's axles over the turn: at each sampled angle, the distance in the limb's plane from an
    axle's centre (where it is then: a link plate's axles move) to every other part reaching into a span of
    heights along the limb's normal, each part's outline hulled in the limb's frame at that angle. Parts in
    relative motion are so compared angle by angle, not as sweeps; a part fixed relative to the plate the
    axle stands in (a rocker bonded under its link plate) needs only ``STILL_GAP_MM`` from the ring."""

    def __init__(self, mech: Mechanism, placed: list[tuple[Any, np.ndarray, np.ndarray]], limb: str,
                 clearance_mm: float):
        """``placed``: each part with its sampled placements and its hull's points there (:func:`_placed`)."""
        lb = mech.limb(limb)
        o = np.asarray(lb.origin_mm, dtype=float)
        basis = np.stack([np.asarray(v, dtype=float) for v in (lb.e1, lb.e2, lb.normal)])
        self.need = clearance_mm + SWEEP_ALLOWANCE_MM
        self.clearance = clearance_mm
        self.items: list[tuple[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.track: dict[str, np.ndarray] = {}
        self.mats: dict[str, np.ndarray] = {}
        self.still: dict[str | None, set[str]] = {}
        for inst, mats, world in placed:
            self.mats[inst.id] = mats
            local = (world - o) @ basis.T
            pts = local[..., :2]
            c = pts.mean(axis=1)
            self.items.append((inst, pts, local[..., 2].min(axis=1), local[..., 2].max(axis=1), c,
                               np.linalg.norm(pts - c[:, None], axis=2).max(axis=1)))
            if inst.kind == "axle" and inst.limb == limb:
                self.track[inst.id] = ((mats[:, :3, 3] - o) @ basis.T)[:, :2]

    def _still(self, plate: str | None) -> set[str]:
        """The parts fixed relative to ``plate`` over the turn (found once per plate)."""
        if plate not in self.still:
            carrier = self.mats.get(plate) if plate is not None else None
            inv = np.linalg.inv(carrier) if carrier is not None else None
            self.still[plate] = set() if inv is None else {
                pid for pid, m in self.mats.items() if np.abs((rel := inv @ m) - rel[0]).max() < 1e-6}
        return self.still[plate]

    def clear(self, axle: str, z0: float, z1: float, r: float, own: set[str], plate: str | None = None) -> bool:
        """True when a ring of radius ``r`` round ``axle`` at heights z0..z1 keeps the clearance (and the
        sampling's allowance) from every part but ``own`` at every sampled angle; from the parts fixed
        relative to ``plate`` (the one the axle stands in), a gap."""
        p = self.track[axle]
        still = self._still(plate)
        for inst, pts, zlo, zhi, c, rad in self.items:
            if inst.id in own:
                continue
            need = r + (STILL_GAP_MM if inst.id in still else self.need)
            # A part in relative motion beyond the span's ends by less than the clearance is as near (the check
            # measures the gap between them in 3-D: a rod's end over a brace's end); not the parts on this axle,
            # whose stack is made to touch.
            reach = 0.01 if inst.id in still or inst.axle == axle else 0.01 - self.clearance
            near = (zhi > z0 + reach) & (zlo < z1 - reach)
            near &= np.linalg.norm(p - c, axis=1) - rad < need
            for k in np.nonzero(near)[0]:
                if float(_poly_distance(p[k:k + 1], _hull2(pts[k]))[0]) < need:
                    return False
        return True


def bush_single_bearings(mech: Mechanism, fab: Fabrication, instances: list, manifolds: list, poses: Any,
                         plan: FramePlan) -> tuple[Mechanism, list, list, FramePlan]:
    """A bushing for every limb axle still turning in one plate only, where it has room.

    The body axles of limbs whose plates are not across the crank's axis (coronal and transverse arms) and the
    axles carried by link plates bear on one 3 mm plate; as for the crank-bar axles the frame could not reach
    (:func:`_bushing`), the washer on the plate's free face becomes a sleeve glued into the plate standing out
    of it, its collar moved out past it, where the collar keeps the clearance from every part of the framed
    assembly at every sampled angle (:class:`_Room`). The solids that change are made again: the axles, their
    collars and bushings, and the plates whose holes are now the sleeve's outside.

    Returns:
        The mechanism, its instances and meshes, and the plan with these axles bushed.
    """
    from cadgen.cad import axle_instances, body_plate_instances, plate_instances
    from cadgen.collide import part_manifolds

    cat = load_catalog(fab.catalog)
    T = float(mech.sheet.thickness_mm)
    clearance = float(mech.layout.clearance_mm)
    plate_z = {p.link: (p.id, float(p.z_mm[0]), float(p.z_mm[1])) for p in mech.parts_of(LinkPlate)}
    done = set(plan.bushed) | set(plan.bearings) | {a for b in mech.parts_of(BearingPlate) for a in b.axles}
    on_body = {j.child for j in mech.joints_of(Rigid) if j.parent == "body"}
    rooms: dict[str, _Room] = {}
    placed = None
    bushed: list[str] = []
    for ax in mech.parts_of(Axle):
        if ax.limb is None or ax.module is None or ax.id in done or ax.z_mm is None:
            continue
        if ax.carrier == "body":
            plate = (f"{ax.limb}/body_plate", 0.0, T)
        elif ax.carrier in on_body:
            # A fixed root plate lies on the body plate: the two are one laminate, the sleeve through both,
            # glued into the body plate.
            plate = (f"{ax.limb}/body_plate", 0.0, plate_z[ax.carrier][2])
        elif ax.carrier in plate_z:
            plate = plate_z[ax.carrier]
        else:
            continue
        if ax.limb not in rooms:
            placed = placed if placed is not None else _placed(instances, manifolds)
            rooms[ax.limb] = _Room(mech, placed, ax.limb, clearance)
        room = rooms[ax.limb]
        if ax.id not in room.track:
            continue

        def clear(z0: float, z1: float, r: float, own: set[str], aid: str = ax.id, room: _Room = room,
                  held: str = plate[0] if ax.carrier in ("body", *on_body) else f"{ax.carrier}/plate") -> bool:
            return room.clear(aid, z0, z1, r, own, held)

        got = _bushing(mech, cat, ax, T, clear, plate) or \
            _inner_bushing(mech, cat, ax, plate, clear, fab.min_wall_mm + fab.clearance_mm / 2)  # as cad._boss
        if got is None or not got[1]:
            continue
        mech = got[0]
        bushed.append(ax.id)
    if not bushed:
        return mech, instances, manifolds, plan
    changed = set(bushed) | {q.id for a in bushed for q in mech.on_axle(a) if isinstance(q, (Collar, Spacer))}
    # The plates whose holes are now the sleeve's outside: the one it is glued in, and a fixed root plate it
    # passes through on the way into the body plate.
    plates = {q.in_plate for q in mech.parts_of(Spacer) if q.in_plate and q.axle in bushed}
    plates |= {c for q in mech.parts_of(Spacer) if q.in_plate and q.axle in bushed for c in q.through or ()}
    plates |= {f"{mech.part(a).carrier}/plate" for a in bushed if mech.part(a).carrier != "body"}
    keep = [k for k, i in enumerate(instances)
            if i.id not in changed and i.id not in plates and not (i.axle in bushed and not mech.get_part(i.id))]
    extra = axle_instances(mech, fab, poses, changed)
    body = {p for p in plates if p.endswith("/body_plate")}
    extra += body_plate_instances(mech, fab, len(poses.crank), body)
    extra += plate_instances(mech, fab, poses, plates - body)
    single = tuple(a for a in plan.single if a not in bushed)
    plan = replace(plan, bushed=tuple(sorted(set(plan.bushed) | set(bushed))), single=single)
    return (mech, [instances[k] for k in keep] + extra, [manifolds[k] for k in keep] + part_manifolds(extra), plan)


# The head's proportions, from the torso (hip to shoulder height; an adult's is some 50 cm, the head 23 cm):
HEAD_OF_TORSO = 0.45  # the head's diameter
NECK_OF_TORSO = 0.12  # from the shoulders to the head's lower edge
SPINE_OF_HEAD = 0.35  # the spine's width


def _plan_head(mech: Mechanism, bearings: list[BearingPlate], plates: dict[str, tuple[np.ndarray, float, float]],
               free_of: dict[str, np.ndarray], ras: _Raster, clearance: float, ea: np.ndarray, axis: np.ndarray,
               rods: list[TieRod], cat: Any) -> tuple[dict[str, tuple[float, ...]], str | None]:
    """A head and spine for the legs' bearing plates where they meet at the midline (one laminate), or why not.

    The head is a disc ``HEAD_OF_TORSO`` of the torso (hip to shoulder) across, its lower edge
    ``NECK_OF_TORSO`` of the torso above the shoulders or the frame's plates (the higher: a head inside the
    box of plates would not be seen; raised arms may still reach above it, as a jumping jack's do), over the
    hips; the spine, ``SPINE_OF_HEAD`` of the head wide, runs
    from the plate's middle up to it. Both must clear every part in the laminate's layer over the turn by
    ``clearance`` (on the frame's raster), keep off the posts and fit the sheet.

    Returns:
        ``head_mm`` per bearing plate id (in its limb's plane coordinates), and a note when there is none.
    """
    legs = [mech.limb(b.limb) for b in bearings if b.against is not None and b.limb.endswith("leg")]
    # Shoulders where the arms' joints are; a transverse arm's plane was lifted above the legs' sweep.
    arms = [lb for lb in mech.limbs if lb.name.endswith("arm") and lb.plane != "transverse"]
    if len(legs) != 2 or not arms:
        return {}, None if len(legs) != 2 else "no head: no arm joint marks the shoulders"
    hip = float(np.mean([np.asarray(lb.origin_mm, dtype=float) @ UP for lb in legs]))
    shoulder = float(np.mean([np.asarray(lb.origin_mm, dtype=float) @ UP for lb in arms]))
    torso = shoulder - hip
    if torso <= 0:
        return {}, "no head: the shoulders are not above the hips"
    d = HEAD_OF_TORSO * torso
    w = SPINE_OF_HEAD * d
    a_c = float(np.mean([np.asarray(lb.origin_mm, dtype=float) @ ea for lb in legs]))
    # Over the hips, above the shoulders and above the frame's plates (which reach round the crank shaft and
    # the arms' stacks): the head tops the body.
    crown = max([shoulder] + [float(q[0][:, 1].max()) for k, q in plates.items() if "/" in k])
    top = np.array([a_c, crown + NECK_OF_TORSO * torso + d / 2])
    ids = [f"{lb.name}/bearing_plate" for lb in legs]
    start = np.mean(plates[ids[0]][0], axis=0)
    shape = [_hull2(np.concatenate([_circle(start, w / 2), _circle(top, w / 2)])), _circle(top, d / 2, 48)]
    mask = ras.fill(shape)
    for pid in ids:
        if mask.any() and free_of[pid][mask].min() < clearance:
            return {}, "no head: the spine or head would meet a part moving in the legs' midline layer"
    s0 = min(plates[pid][1] for pid in ids)
    s1 = max(plates[pid][2] for pid in ids)
    pts = np.concatenate(shape)
    for r in rods:
        c0, ax_ = np.asarray(r.start_mm, dtype=float), np.asarray(r.axis, dtype=float)
        if abs(float(ax_ @ UP)) > 0.999 and s0 - 10 < float(c0 @ axis) < s1 + 10 and \
                pts[:, 0].min() - 10 < float(c0 @ ea) < pts[:, 0].max() + 10:
            return {}, "no head: a post stands where the spine would go"
    if not _fits_sheet(np.concatenate([plates[ids[0]][0], pts]), mech, cat):
        return {}, "no head: the bearing plate grown to the head does not fit the sheet"
    out = {}
    for lb, pid in zip(legs, ids):
        o, e1, e2 = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2))

        def plane(ab: np.ndarray) -> tuple[float, float]:
            q = float(ab[0]) * ea + float(ab[1]) * UP - o
            return float(q @ e1), float(q @ e2)

        out[pid] = (*plane(start), *plane(top), float(d), float(w))
    return out, None


def _rod_fittings(rid: str, faces: list[tuple[float, int]], washer: Any, nut: Any) -> list[Any]:
    """A washer and a nut against each face (distance along the rod, side) a rod clamps."""
    rel = [f for f, _ in faces]
    sides = tuple(sd for _, sd in faces)
    w_at = tuple(f + sd * WASHER_GAP_MM for f, sd in zip(rel, sides))
    n_at = tuple(f + sd * (WASHER_GAP_MM + washer.length_mm) for f, sd in zip(rel, sides))
    return [Washer(id=f"{rid}/washers", limb=None, module=None, carrier="body", catalog_id=washer.id, rod=rid,
                   at_mm=w_at, sides=sides, thickness_mm=washer.length_mm, outer_mm=washer.head_diameter_mm,
                   quantity=len(rel)),
            Nut(id=f"{rid}/nuts", limb=None, module=None, carrier="body", catalog_id=nut.id, rod=rid, at_mm=n_at,
                sides=sides, thickness_mm=nut.length_mm, outer_mm=nut.head_diameter_mm, quantity=len(rel))]


def _sampled_worlds(instances: list, manifolds: list, verts: dict[int, np.ndarray]) -> list[tuple[Any, np.ndarray]]:
    """Each part's convex hull vertices placed at (up to 72 of) the sampled angles: (instance, (n, 3) points).

    A part that stands still gets one; the frame's own parts (an earlier plan's) none.
    """
    out = []
    for inst, man in zip(instances, manifolds):
        h = verts.get(id(man))
        if h is None or is_frame_instance(inst):
            continue
        mats = inst.matrices[::-(-len(inst.matrices) // MAX_PLAN_POSES)]
        if np.abs(mats - mats[0]).max() < 1e-9:
            mats = mats[:1]  # it stands still: one view
        out += [(inst, h @ m[:3, :3].T + m[:3, 3]) for m in mats]
    return out


def _layer_along(mech: Mechanism, g: str, d: np.ndarray, T: float) -> tuple[float, float]:
    """Where limb ``g``'s body plate (0 to T along its normal) lies along the direction ``d``."""
    lb = mech.limb(g)
    x0 = float(np.asarray(lb.origin_mm, dtype=float) @ d)
    x1 = x0 + T * float(np.asarray(lb.normal, dtype=float) @ d)
    return min(x0, x1), max(x0, x1)


def _below_stack(mech: Mechanism, cat: Any, g: str) -> tuple[float, tuple[float, float] | None]:
    """Where a second bearing plate's far face goes below limb ``g``'s stack (the bearing gap past its lowest
    part; its mitre pair and bracket excepted), and the heights its mitre bracket with its washer and collar
    takes along the limb's normal (None without a bracket)."""
    T = float(mech.sheet.thickness_mm)
    zs = [z for q in mech.parts if q.limb == g and q.z_mm is not None and not isinstance(q, (Axle, BevelPair))
          and not q.id.startswith(f"{g}/mitre_bracket") for z in q.z_mm]
    zb1 = min(zs + [0.0]) - bearing_gap(mech)
    site = _bracket_site(mech, cat, g)
    if site is None:
        return zb1, None
    zbr = site[2]
    br = BearingPlate(id=f"{g}/mitre_bracket", limb=g, module=None, carrier="body", z_mm=(zbr, zbr + T),
                      axles=(site[0].axle,), crank=False)
    zf = [z for f in bracket_fittings(mech, cat, br) if f.z_mm is not None for z in f.z_mm] + [zbr, zbr + T]
    return zb1, (min(zf), max(zf))


def _reaching(mech: Mechanism, g: str, zb0: float, where: Any, clear: Any
              ) -> tuple[list[tuple[str, np.ndarray]], dict[str, tuple[float, float]]]:
    """Limb ``g``'s body axles a second plate from ``zb0`` along its normal can carry: each lengthened to it
    where ``clear(axle, xy, z0)`` says its rod from ``z0`` down clears the parts (``where(point)``: the
    axle's place in the view the caller tests in), and the mitre pair's output axle, which runs past it.
    Returns them with their places, and the lengthened axles' new ``z_mm``."""
    lb = mech.limb(g)
    o, e1, e2 = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2))
    bevel = next(mech.parts_of(BevelPair, g), None)
    drive = bevel.axle if bevel is not None else None
    kept: list[tuple[str, np.ndarray]] = []
    longer: dict[str, tuple[float, float]] = {}
    for ax in mech.parts_of(Axle, g):
        if ax.carrier != "body" or ax.position_mm is None or ax.z_mm is None:
            continue
        xy = where(o + float(ax.position_mm[0]) * e1 + float(ax.position_mm[1]) * e2)
        z0, z1 = float(ax.z_mm[0]), float(ax.z_mm[1])
        if z0 <= zb0 + 1e-6:
            if ax.id == drive:  # the output axle runs on past the plate to the crank shaft
                kept.append((ax.id, xy))
        elif clear(ax, xy, z0):
            kept.append((ax.id, xy))
            longer[ax.id] = (zb0, z1)
    return kept, longer


def _level_bearing(mech: Mechanism, cat: Any, g: str, plan_views: list[tuple[Any, np.ndarray, float, float]],
                   T: float, clearance: float) -> tuple[tuple[float, float, list[tuple[str, np.ndarray]],
                                                            dict[str, tuple[float, float]], bool] | None, str | None]:
    """A second bearing plate below a horizontal body plate's stack (a transverse arm's), or why not.

    As for an upright limb (:func:`_plan_upright_bearing`): beyond the stack's lowest part by the bearing gap,
    each body axle whose rod, lengthened down to it, clears every part seen from above (``plan_views``) at
    every sampled angle reaches it; the mitre pair's output axle runs through it already. The plate is held on
    the limb's posts (:func:`_plan_posts` places them so that it clears its layer). Where the mitre bracket
    (and the collar on it) leaves no room for another plate between it and the stack, the bracket is that
    plate: the body axles reach down into it.

    Returns:
        (its heights along the limb's normal, the axles it carries with their (a, s), the lengthened axles'
        new ``z_mm``, whether it is the mitre bracket), or None and why not.
    """
    lb = mech.limb(g)
    o, nrm = np.asarray(lb.origin_mm, dtype=float), np.asarray(lb.normal, dtype=float)
    if float(nrm @ UP) < 0.999:
        return None, "its body plate faces down: no bearing plate below its stack"
    axis = np.asarray(mech.crank.axis, dtype=float) / np.linalg.norm(mech.crank.axis)
    ea = np.cross(axis, UP)
    ea /= np.linalg.norm(ea)
    zb1, bracket = _below_stack(mech, cat, g)
    zb0 = zb1 - T
    merged = bracket is not None and zb0 < bracket[1] + bearing_gap(mech)
    if merged:  # the bracket's plate itself
        site = _bracket_site(mech, cat, g)
        zb0, zb1 = site[2], site[2] + T
    pz = float(o @ UP)

    def clear(ax: Axle, xy: np.ndarray, z0: float) -> bool:
        h0, h1 = pz + zb0, pz + z0
        r = float(ax.diameter_mm) / 2 + clearance + SWEEP_ALLOWANCE_MM
        return all(float(_poly_distance(xy[None], v)[0]) >= r for inst, v, lo, hi in plan_views
                   if inst.id not in (ax.id, f"{g}/body_plate") and hi > h0 + 0.01 and lo < h1 - 0.01)

    kept, longer = _reaching(mech, g, zb0, lambda pt: np.array([pt @ ea, pt @ axis]), clear)
    if not longer:
        return None, "no body axle can reach a second bearing plate below its stack clear of its parts"
    return (zb0, zb1, kept, longer, merged), None


def _plan_upright_bearing(mech: Mechanism, cat: Any, g: str, worlds: list[tuple[Any, np.ndarray]], floor: float,
                          T: float, clearance: float, ea: np.ndarray, axis: np.ndarray, margin: float
                          ) -> tuple[tuple[BearingPlate, tuple[float, float], tuple[float, float],
                                           dict[str, tuple[float, float]], np.ndarray] | None, str | None]:
    """A second bearing plate for an upright limb's body axles (a coronal arm's, across the body), or why not.

    Such a limb's root axles carry parts on both faces of its body plate (gear D above, its pulleys below;
    the joint's pulley R below, the rocker above), so no bushing fits them: like a leg's, the plate goes
    beyond the stack's inner end (``bearing_gap`` past its lowest part; its mitre pair and bracket excepted),
    and each body axle whose lengthened rod clears every part at every sampled angle reaches it. Unlike a
    leg's it is not on the tie rods: it stands on the base on a foot of its own (:func:`_plan_side_foot`), as
    the mitre bracket does. The mitre pair's output axle, which runs past it, turns in it too.

    Returns:
        (the plate, its foot's span along the crank's axis, its layer along ``ea``, the lengthened axles'
        new ``z_mm``, its outline seen along its normal in (along the crank's axis, up)), or None and why not.
    """
    lb = mech.limb(g)
    o, nrm = np.asarray(lb.origin_mm, dtype=float), np.asarray(lb.normal, dtype=float)
    zb1, bracket = _below_stack(mech, cat, g)
    zb0 = zb1 - T
    if bracket is not None and bracket[0] - bearing_gap(mech) < zb1 and bracket[1] + bearing_gap(mech) > zb0:
        return None, "its mitre bracket stands where a second bearing plate would (its body axles keep one)"
    layer = tuple(sorted((float((o + zb0 * nrm) @ ea), float((o + zb1 * nrm) @ ea))))
    side = np.stack([axis, UP])
    views = [(inst, world, float((world @ ea).min()), float((world @ ea).max())) for inst, world in worlds]

    def clear(ax: Axle, pt: np.ndarray, z0: float) -> bool:
        x0, x1 = sorted((float((o + zb0 * nrm) @ ea), float((o + z0 * nrm) @ ea)))
        r = float(ax.diameter_mm) / 2 + clearance + SWEEP_ALLOWANCE_MM
        for inst, world, lo, hi in views:
            if inst.id == ax.id or inst.id == f"{g}/body_plate" or hi <= x0 + 0.01 or lo >= x1 - 0.01:
                continue
            if float(_poly_distance(pt[None], _hull2(world @ side.T))[0]) < r:
                return False
        return True

    kept, longer = _reaching(mech, g, zb0, lambda pt: np.array([pt @ axis, pt @ UP]), clear)
    if not longer:
        return None, "no body axle can reach a second bearing plate beyond its stack clear of its parts"
    outline = _hull2(np.concatenate([_circle(pt, margin) for _, pt in kept]))
    span, why = _plan_side_foot(mech, g, worlds, floor, T, clearance, ea, axis, cat, layer, outline,
                                4 * TAB_WIDTH_MM, "its bearing plate")
    if why:
        return None, why + " (its body axles keep one bearing)"
    plate = BearingPlate(id=f"{g}/bearing_plate", limb=g, module=None, carrier="body", z_mm=(zb0, zb1),
                         axles=tuple(aid for aid, _ in kept), crank=False)
    return (plate, span, layer, longer, outline), None


BRACE_SPACING_MM = 40.0  # a coronal arm's two braces at least this far apart


def _frame_obstacles(frame_plates: list[str], plates: dict[str, tuple[np.ndarray, float, float]],
                     extra: list[np.ndarray], foot: np.ndarray, feet: list[str], rods: list[TieRod], washer: Any,
                     ea: np.ndarray, axis: np.ndarray) -> list[tuple[np.ndarray, float, float, bool]]:
    """The frame's plates (grown to their rods and feet) and its tie rods with their washers, as boxes seen
    from the front (along ``ea``: (along the crank's axis, up)) with their extent along ``ea`` (and False: not a
    shaft through a plate, see :func:`_plan_braces`)."""
    out = []
    for pid in frame_plates:
        pts = np.concatenate([plates[pid][0]] + extra + ([foot] if pid.split("/")[0] in feet else []))
        b0, b1 = float(pts[:, 1].min()), float(pts[:, 1].max())
        y0, y1 = plates[pid][1], plates[pid][2]
        out.append((np.array([[y0, b0], [y1, b0], [y1, b1], [y0, b1]]), float(pts[:, 0].min()), float(pts[:, 0].max()),
                    False))
    w = washer.head_diameter_mm / 2
    for r in rods:
        c0 = np.asarray(r.start_mm, dtype=float)
        a, b = float(c0 @ ea), float(c0 @ UP)
        y0, y1 = float(c0 @ axis), float(c0 @ axis) + float(r.length_mm)
        out.append((np.array([[y0, b - w], [y1, b - w], [y1, b + w], [y0, b + w]]), a - w, a + w, False))
    return out


def _upright_obstacles(mech: Mechanism, brackets: list[BearingPlate], uprights: dict[str, tuple],
                       side_feet: dict[str, tuple[float, float]], layers: dict[str, tuple[float, float]],
                       margin: float, floor: float, ea: np.ndarray, axis: np.ndarray, g: str
                       ) -> list[tuple[np.ndarray, float, float, bool]]:
    """What the frame stands up across the body beside limb ``g``'s plates, seen from the front with its extent
    along ``ea`` and whether it is a shaft through a plate: the other upright limbs' bearing plates on their
    feet, the mitre brackets on theirs, and the axles lengthened into bearing plates (the solids planned on
    have them short)."""
    out = []
    side = np.stack([axis, UP])
    from solver.kinematics import to_body

    for h, (plate, bspan, layer, longer, outline) in uprights.items():
        for aid in longer:
            ax = mech.part(aid)
            pt = to_body(mech, ax.limb, np.asarray(ax.position_mm, dtype=float))
            xs = sorted(float(to_body(mech, ax.limb, np.asarray(ax.position_mm, dtype=float), float(z)) @ ea)
                        for z in ax.z_mm)
            out.append((_circle(pt @ side.T, float(ax.diameter_mm) / 2, 16), xs[0], xs[1], True))
        if h != g:
            out.append((_hull2(np.concatenate([outline, _foot_rect(bspan, floor)])), *layer, False))
            if h in side_feet and h in layers:
                out.append((_foot_rect(side_feet[h], floor), *layers[h], False))
    for b in brackets:
        if b.id in side_feet and b.id in layers:
            ax = mech.part(b.axles[0])
            pt = to_body(mech, b.limb, np.asarray(ax.position_mm, dtype=float))
            out.append((_hull2(np.concatenate([_circle(pt @ side.T, margin), _foot_rect(side_feet[b.id], floor)])),
                        *layers[b.id], False))
    return out


def _plan_braces(mech: Mechanism, g: str, worlds: list[tuple[Any, np.ndarray]],
                 obstacles: list[tuple[np.ndarray, float, float, bool]], floor: float, clearance: float,
                 ea: np.ndarray, axis: np.ndarray, margin: float, cat: Any,
                 body: tuple[tuple[float, float], tuple[float, float]],
                 bearing: tuple[tuple[float, float], tuple[float, float], np.ndarray],
                 washer: Any, nut: Any, rod_d: float, stack: float
                 ) -> tuple[list[tuple[TieRod, list[Any]]], str | None]:
    """Two tie rods joining an upright limb's body plate and its bearing plate (a coronal arm's), or why not.

    Seen from the front (along the plates' normal, ``ea``; ``worlds`` from :func:`_sampled_worlds`), a rod
    goes where its washers and nuts, a pair clamping each face of both plates, clear every part they pass
    between and beyond the plates over the turn by ``clearance`` plus the sweep allowance (and the frame's
    other pieces, ``obstacles``), nearest the two plates as they stand on their feet; each plate, grown round
    the rods (and with its foot), must clear the parts in its own layer and fit the sheet. The two rods are at
    least ``BRACE_SPACING_MM`` apart.

    Args:
        body: The body plate's layer along ``ea`` and its foot's span along the crank's axis.
        bearing: The bearing plate's layer along ``ea``, its foot's span and its outline from the front.

    Returns:
        Each rod with its washers and nuts, or an empty list and why not.
    """
    side = np.stack([axis, UP])
    (xa, xb), fspan = body
    (ya, yb), bspan, b_outline = bearing
    pid, bid = f"{g}/body_plate", f"{g}/bearing_plate"
    x_lo, x_hi = min(xa, ya) - stack - 1.0, max(xb, yb) + stack + 1.0
    studs = {p.id for p in mech.parts_of(Stud)}
    glued = {q.id for q in mech.parts_of(Spacer) if q.in_plate} | \
        {q.id for q in mech.parts_of(Pin) if q.fit == "bond" and pid in q.joins}
    views = []
    body_outline = None
    for inst, world in worlds:
        xs = world @ ea
        if inst.id == pid:
            if body_outline is None:
                body_outline = _hull2(world @ side.T)
            continue
        views.append((inst, _hull2(world @ side.T), float(xs.min()), float(xs.max())))
    if body_outline is None:
        return [], "its body plate is not in the assembly"
    outlines = {pid: _hull2(np.concatenate([body_outline, _foot_rect(fspan, floor)])),
                bid: _hull2(np.concatenate([b_outline, _foot_rect(bspan, floor)]))}
    pts = np.concatenate(list(outlines.values()))
    ras = _Raster(pts.min(axis=0) - 3 * margin, pts.max(axis=0) + 3 * margin)

    def hits(x0: float, x1: float, shafts: bool) -> list[np.ndarray]:
        """Outlines reaching into x0..x1 along ``ea``; with ``shafts`` False the shafts through a plate's holes
        (axles, studs and their stacks, bushings and bond pins glued in it) are left out."""
        out = [o for o, a0, a1, shaft in obstacles if a1 > x0 + 0.01 and a0 < x1 - 0.01 and (shafts or not shaft)]
        for inst, poly, a0, a1 in views:
            if a1 <= x0 + 0.01 or a0 >= x1 - 0.01:
                continue
            if not shafts and (inst.kind in ("axle", "stud") or inst.axle in studs or inst.id in glued):
                continue
            out.append(poly)
        return out

    need = washer.head_diameter_mm / 2 + clearance + SWEEP_ALLOWANCE_MM
    # Parts beyond the rod's ends by less than the clearance are in its way too (their gap is measured in 3-D).
    rod_free = ras.free_distance(ras.fill(hits(x_lo - clearance + 0.02, x_hi + clearance - 0.02, True)))
    layer_free = {pid: ras.free_distance(ras.fill(hits(xa, xb, False))),
                  bid: ras.free_distance(ras.fill(hits(ya, yb, False)))}
    step = max(1, round(2.0 / ras.res))
    iy, ix = np.nonzero(rod_free[::step, ::step] >= need)
    cand = np.stack([ix * step, iy * step], axis=1) * ras.res + ras.lo
    # The plates round a rod, and its nuts, stay above the base (the plates stand on it by their feet).
    cand = cand[cand[:, 1] >= floor + max(margin, need) + 1.0]
    if not len(cand):
        return [], "no room for tie rods between its body plate and its bearing plate (they stand unbraced)"
    cost = sum(_poly_distance(cand, o) for o in outlines.values())

    def fits(rods: list[np.ndarray]) -> bool:
        """Both plates grown round these rods clear their layers and fit the sheet."""
        rings = [_circle(q, margin) for q in rods]
        for q, o in outlines.items():
            grown = _hull2(np.concatenate([o] + rings))
            mask = ras.fill([grown])
            if (mask.any() and layer_free[q][mask].min() < clearance) or not _fits_sheet(grown, mech, cat):
                return False
        return True

    chosen: list[np.ndarray] = []
    first = next((k for k in np.argsort(cost, kind="stable")[:600] if fits([cand[k]])), None)
    if first is not None:
        chosen.append(cand[first])
        # The second as far from the first as the plates allow (growing them little): the farther apart,
        # the stiffer the pair.
        far = np.linalg.norm(cand - cand[first], axis=1)
        order = np.lexsort((-far, np.floor((cost - cost[first]) / BRACE_SPACING_MM)))
        second = next((k for k in order[:600] if far[k] >= BRACE_SPACING_MM and fits([cand[first], cand[k]])), None)
        if second is not None:
            chosen.append(cand[second])
    if len(chosen) < 2:
        return [], (f"room for {len(chosen)} of 2 tie rods between its body plate and its bearing plate "
                    "(they stand unbraced)")
    faces = sorted([(xa - x_lo, -1), (xb - x_lo, 1), (ya - x_lo, -1), (yb - x_lo, 1)])
    out = []
    for k, c in enumerate(chosen):
        rid = f"frame/{g}_brace_{k + 1}"
        start = c[0] * axis + c[1] * UP + x_lo * ea
        rod = TieRod(id=rid, limb=None, module=None, carrier="body", catalog_id=_stock(cat, rod_d),
                     start_mm=tuple(float(v) for v in start), axis=tuple(float(v) for v in ea),
                     length_mm=float(x_hi - x_lo), diameter_mm=rod_d, plates=(pid, bid),
                     faces_mm=tuple(float(f) for f, _ in faces))
        out.append((rod, _rod_fittings(rid, faces, washer, nut)))
    return out, None


def _plan_side_foot(mech: Mechanism, g: str, worlds: list[tuple[Any, np.ndarray]], floor: float, T: float,
                    clearance: float, ea: np.ndarray, axis: np.ndarray, cat: Any,
                    layer: tuple[float, float] | None = None, outline: np.ndarray | None = None,
                    width: float = 0.0, what: str = "its body plate") -> tuple[tuple[float, float], str | None]:
    """The span along the crank's axis of a foot for limb ``g``'s upright body plate across the body, or why not.

    Seen along the plate's normal (``worlds``, from :func:`_sampled_worlds`): the outlines of the parts in its
    own layer at the sampled angles (the
    shafts through its holes excepted) on a raster; the plate grown down to a foot on the base must clear
    them by ``clearance``. The foot is ``FOOT_WIDTH_MM`` wide (or the plate's width, if less), under the
    plate's middle, or moved along the plate until it clears.

    A mitre bracket standing in front of the crank shaft is planned the same way: its ``layer`` along ``ea``,
    its ``outline`` seen along its normal (round its axle's hole) and its foot's ``width``, from under the
    axle outwards.
    """
    xa, xb = _layer_along(mech, g, ea, T) if layer is None else layer
    side = np.stack([axis, UP])
    studs = {p.id for p in mech.parts_of(Stud)}
    views, plate = [], outline
    for inst, world in worlds:
        if inst.id == f"{g}/body_plate" and outline is None:
            plate = _hull2(world @ side.T) if plate is None else plate
            continue
        if inst.kind in ("axle", "stud") or inst.axle in studs:
            continue
        xs = world @ ea
        if xs.max() > xa + 0.01 and xs.min() < xb - 0.01:
            views.append(_hull2(world @ side.T))
    if plate is None:
        return (0.0, 0.0), f"{what} is not in the assembly"
    if outline is None:
        span = float(plate[:, 0].max() - plate[:, 0].min())
        w = min(FOOT_WIDTH_MM, span)
        if w < 4 * TAB_WIDTH_MM:
            return (0.0, 0.0), f"its body plate is {span:.0f} mm wide: too narrow for a foot with two tabs"
        mid = float(plate[:, 0].min() + plate[:, 0].max()) / 2
        lo, hi = float(plate[:, 0].min()) + w / 2, float(plate[:, 0].max()) - w / 2
    else:  # a bracket: its foot from under its axle outwards, away from the body's middle, up to a foot's width
        w = width
        mid = float(plate[:, 0].min() + plate[:, 0].max()) / 2
        out = 1.0 if mid >= 0 else -1.0
        lo, hi = sorted((mid, mid + out * FOOT_WIDTH_MM))
    pts = np.concatenate([plate] + views + [np.array([[plate[:, 0].min(), floor]])])
    ras = _Raster(pts.min(axis=0) - 40.0 - w, pts.max(axis=0) + 40.0 + w)
    free = ras.free_distance(ras.fill(views))
    # From the middle outwards, 2 mm at a time.
    for c in sorted(np.arange(lo, hi + 1e-9, 2.0), key=lambda v: abs(v - mid)) or [mid]:
        foot = _foot_rect((c - w / 2, c + w / 2), floor)
        grown = _hull2(np.concatenate([plate, foot]))
        mask = ras.fill([grown])
        if (not mask.any() or free[mask].min() >= clearance) and _fits_sheet(grown, mech, cat):
            return (float(c - w / 2), float(c + w / 2)), None
    return (0.0, 0.0), f"no room below {what} for a foot to the base, clear of the parts in its layer"


def _plan_posts(mech: Mechanism, g: str, plan_views: list[tuple[Any, np.ndarray, float, float]],
                blocks: list[tuple[np.ndarray, float, float]], floor: float, T: float, clearance: float,
                margin: float, need_rod: float, stack: float,
                bracket: tuple[np.ndarray, float, float, str] | None = None,
                bearing: tuple[list[np.ndarray], float, float, set[str], list[tuple[np.ndarray, float]]] | None = None
                ) -> tuple[list[tuple[float, float]], str | None, bool, bool]:
    """Two sites (a, s) for posts from the base up through limb ``g``'s horizontal body plate, or why not, and
    whether a bracket on them can hold the mitre pair's output axle, and whether a bearing plate on them can
    carry the body axles.

    ``bracket``: the output axle's (a, s), the bracket's layer (bottom and top heights) and the axle's id; the
    bracket (a plate round the axle and the two posts) must clear the parts in its layer, the posts are
    chosen so that it does where they can be. ``bearing``: likewise a second bearing plate's axles (a, s), its
    layer, their ids, and the rods lengthened to reach it ((a, s), radius): the posts keep clear of those too.

    Everything is seen from above (``plan_views``, from :func:`_sampled_worlds`): each part's convex outline
    in (a, s) and its height range, at every sampled angle. A post's rod, with the washers and nuts on the plate, must clear every part reaching
    into its height (from the base up to the plate's upper nut) by ``need_rod``; the plate grown round the
    posts must clear the parts in its own layer by ``clearance`` (the shafts through its holes excepted).
    """
    lb = mech.limb(g)
    pz = float(np.asarray(lb.origin_mm, dtype=float) @ UP)
    z_top = pz + T + stack + 0.5
    views = plan_views
    plate_xy = next((xy for inst, xy, _, _ in views if inst.id == f"{g}/body_plate"), None)
    if plate_xy is None:
        return [], "its body plate is not in the assembly", False
    pts = np.concatenate([v for _, v, _, _ in views] + [b for b, _, _ in blocks])
    ras = _Raster(pts.min(axis=0) - 40.0, pts.max(axis=0) + 40.0)
    own = f"{g}/body_plate"
    rod_free = ras.free_distance(ras.fill(
        [xy for inst, xy, z0, z1 in views if inst.id != own and z1 > floor and z0 < z_top]
        + [b for b, z0, z1 in blocks if z1 > floor and z0 < z_top]
        + ([_circle(xy, r, 16) for xy, r in bearing[4]] if bearing is not None else [])))
    studs = {p.id for p in mech.parts_of(Stud)}
    layer_free = ras.free_distance(ras.fill(
        [xy for inst, xy, z0, z1 in views if inst.id != own and inst.kind not in ("axle", "stud")
         and inst.axle not in studs and z1 > pz + 0.01 and z0 < pz + T - 0.01]))
    step = max(1, round(2.0 / ras.res))
    iy, ix = np.nonzero(rod_free[::step, ::step] >= need_rod)
    cand = np.stack([ix * step, iy * step], axis=1) * ras.res + ras.lo
    if not len(cand):
        return [], "no room for a post from the base to its body plate", False, False
    order = np.argsort(_poly_distance(cand, plate_xy), kind="stable")
    slab_free = None
    if bracket is not None:  # the mitre bracket's layer: everything but the output axle through it
        axle_xy, b0, b1, axle_id = bracket
        slab_free = ras.free_distance(ras.fill(
            [xy for inst, xy, z0, z1 in views if inst.id != axle_id and z1 > b0 + 0.01 and z0 < b1 - 0.01]))
    bearing_free = None
    if bearing is not None:  # the bearing plate's layer: everything but the axles through it
        _, c0, c1, through, _ = bearing
        bearing_free = ras.free_distance(ras.fill(
            [xy for inst, xy, z0, z1 in views if inst.id not in through and z1 > c0 + 0.01 and z0 < c1 - 0.01]))

    def holds(points: Any, free: np.ndarray, chosen: list[np.ndarray]) -> bool:
        """A plate round ``points`` and the posts clears the parts in its layer (``free``)."""
        held = _hull2(np.concatenate([_circle(xy, margin) for xy in np.atleast_2d(points)]
                                     + [_circle(q, margin) for q in chosen]))
        mask = ras.fill([held])
        return not (mask.any() and free[mask].min() < clearance)

    def pick(with_bracket: bool, with_bearing: bool = False) -> list[np.ndarray]:
        chosen: list[np.ndarray] = []
        for idx in order[:4000]:
            c = cand[idx]
            if any(np.linalg.norm(c - q) < POST_SPACING_MM for q in chosen):
                continue
            grown = _hull2(np.concatenate([plate_xy] + [_circle(q, margin) for q in chosen + [c]]))
            mask = ras.fill([grown])
            if mask.any() and layer_free[mask].min() < clearance:
                continue
            if with_bracket and not holds(axle_xy, slab_free, chosen + [c]):
                continue
            if with_bearing and not holds(np.asarray(bearing[0]), bearing_free, chosen + [c]):
                continue
            chosen.append(c)
            if len(chosen) == 2:
                break
        return chosen

    # Both plates held if the posts can be placed so; else the bracket (it holds the output axle along its
    # length); else the bearing plate; else posts alone.
    tries = [(b, p) for b, p in ((True, True), (True, False), (False, True), (False, False))
             if (slab_free is not None or not b) and (bearing_free is not None or not p)]
    for with_bracket, with_bearing in tries:
        chosen = pick(with_bracket, with_bearing)
        if len(chosen) == 2:
            return [(float(q[0]), float(q[1])) for q in chosen], None, with_bracket, with_bearing
    return [], f"room for {len(chosen)} of 2 posts from the base to its body plate", False, False


def _stock(cat: Any, d: float) -> str | None:
    rods = [a for a in cat.axles if a.profile == ROD_STOCK_PROFILE and abs(a.diameter_mm - d) < 1e-9]
    return rods[0].id if rods else None


def _foot(a_c: float, floor: float) -> np.ndarray:
    """The foot's rectangle in (a, b): ``FOOT_WIDTH_MM`` wide, from the base's top up."""
    return _foot_rect((a_c - FOOT_WIDTH_MM / 2, a_c + FOOT_WIDTH_MM / 2), floor)


def _foot_rect(span: tuple[float, float], floor: float) -> np.ndarray:
    """A foot seen along its plate's normal: its span along the plate, ``FOOT_HEIGHT_MM`` from the base up."""
    y0, y1 = span
    return np.array([[y0, floor], [y1, floor], [y1, floor + FOOT_HEIGHT_MM], [y0, floor + FOOT_HEIGHT_MM]])


def _tabs(span: tuple[float, float]) -> list[tuple[float, float]]:
    """A tab near each end of a foot (along ``a``)."""
    a0, a1 = span
    inset = TAB_WIDTH_MM / 2
    return [(a0 + inset, a0 + inset + TAB_WIDTH_MM), (a1 - inset - TAB_WIDTH_MM, a1 - inset)]


def _fits_sheet(pts: np.ndarray, mech: Mechanism, cat: Any) -> bool:
    """Whether a plate of this outline (plus its margin) fits the sheet either way round."""
    sheet = cat.sheet(mech.sheet.catalog_id)
    w, h = pts.max(axis=0) - pts.min(axis=0) + 2 * 10.0
    return (w <= sheet.width_mm and h <= sheet.height_mm) or (h <= sheet.width_mm and w <= sheet.height_mm)


def apply_frame(mech: Mechanism, fab: Fabrication, instances: list, manifolds: list, poses: Any
                ) -> tuple[Mechanism, list, list, FramePlan]:
    """Plan the frame (:func:`plan_frame`) and swap its parts into the assembly.

    The body plates are made again (rod holes, feet), the lengthened axles too; the bearing plates, tie rods,
    nuts, washers and base are added. ``poses`` are the instances' crank angles.

    Returns:
        The framed mechanism, its instances and meshes, and the plan.
    """
    from cadgen.cad import axle_instances, frame_instances
    from cadgen.collide import part_manifolds

    if any(is_frame_instance(i) for i in instances):
        # A framed mechanism read back: plan on its plates as they were before (no rod holes, no feet).
        bare = mech.replace(parts=tuple(p for p in mech.parts if not is_frame_part(p)))
        plates = [i for i in frame_instances(bare, fab, len(poses.crank)) if i.kind == "body_plate"]
        fresh = {i.id: (i, m) for i, m in zip(plates, part_manifolds(plates))}
        pairs = [fresh.get(i.id, (i, m)) for i, m in zip(instances, manifolds)]
        instances, manifolds = [i for i, _ in pairs], [m for _, m in pairs]
    framed, plan = plan_frame(mech, fab, instances, manifolds)
    # The lengthened axles, and the brackets' washers and collars (on their output axles), are drawn like a
    # limb's parts.
    changed = set(plan.bearings) | {p.id for p in framed.parts
                                    if isinstance(p, (Collar, Spacer)) and _bracket_fitting(p.id)}
    # A bushed axle, its moved collar and its bushing too (the washer the bushing replaced is gone).
    changed |= set(plan.bushed) | {q.id for a in plan.bushed for q in framed.on_axle(a)
                                   if isinstance(q, (Collar, Spacer))}
    gone = {i.id for i in instances if i.axle in plan.bushed and not framed.get_part(i.id)}
    # Everything the frame makes is made again (a framed mechanism read back has its old frame in it).
    keep = [k for k, i in enumerate(instances) if not is_frame_instance(i) and i.kind != "body_plate"
            and i.id not in changed and i.id not in gone]
    extra = axle_instances(framed, fab, poses, changed) if changed else []
    extra += frame_instances(framed, fab, len(poses.crank))
    instances, manifolds = [instances[k] for k in keep] + extra, [manifolds[k] for k in keep] + part_manifolds(extra)
    return bush_single_bearings(framed, fab, instances, manifolds, poses, plan)
