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
import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import build123d as bd
import numpy as np

from cadgen_base.errors import InfeasibleDesignError
from cadgen.fabrication import Fabrication
from cadgen.gears import GearSpec, gear_outline, gear_solid
from cadgen.profiles import (
    D_FLAT, Contour, Hole, Profile, bar, contour_area, contour_points, hull_of_circles, hull_plate, offset_polygon,
    point_in_polygon, timing_mark, union_of_hulls)
from parts_catalog import Bearing, load_catalog
from solver.kinematics import Poses, frame_angle, frame_origin, plane_crank_trace, simulate, to_frame
from solver.mechanism.build import CAP_MM
from solver.cam import track_pitch_curve
from solver.geometry import convex_hull, edge_distance
from solver.mechanism import (
    Axle, BasePlate, BearingPlate, Belt, BevelPair, Cam, CamPlate, Collar, CouplerBar, CrankBar, CrankHandle, Follower,
    LaserPart, Limb, LinkPlate, Idler, Mechanism, Mesh, Nut, Part, Pin, Pulley, Rigid, RockerBar, RodFitting, Roller,
    RubberFoot, Spacer, SpurGear, Stud, TieRod, keyed)


COLORS = {
    "spur_gear": "orange", "crank_bar": "royalblue", "rocker_bar": "royalblue", "coupler_bar": "deepskyblue",
    "link_plate": "burlywood", "body_plate": "tan", "pulley": "silver", "belt": "black", "axle": "gray",
    "bevel_pair": "gold", "crank_handle": "sienna", "shoulder_plate": "wheat", "pin": "gray",
    "tie_rod": "dimgray", "bearing_plate": "tan", "hex_nut": "lightgray", "washer": "silver", "base_plate": "peru",
    "rubber_foot": "black",
    "collar": "dimgray", "spacer": "ivory",
}
UP = np.array([0.0, 0.0, 1.0])


CRANK_SHAFT = "crank/shaft"
# A stock part's bore is this much over the rod's nominal diameter (a slip fit: the set screw holds it).
STOCK_BORE_ALLOWANCE_MM = 0.05


def _plane_coords(limb: Limb, point: np.ndarray) -> tuple[float, float]:
    o, e1, e2 = (np.asarray(v, dtype=float) for v in (limb.origin_mm, limb.e1, limb.e2))
    d = np.asarray(point, dtype=float) - o
    return float(d @ e1), float(d @ e2)


def crank_trace(mech: Mechanism, limb: Limb) -> tuple[float, float]:
    """In-plane position of the crank's drive for a limb (:func:`solver.kinematics.plane_crank_trace`)."""
    x, y = plane_crank_trace(mech, limb.name)
    return float(x), float(y)


def _axle_diameter(mech: Mechanism, p: Part) -> float:
    ax = mech.get_part(p.axle)
    return float(ax.diameter_mm) if isinstance(ax, (Axle, Stud)) else 5.0


def _boss(hole_d: float, width: float, fab: Fabrication) -> float:
    """Radius of a bar's end round a hole: half the bar's width, or more to keep ``min_wall_mm`` of wood."""
    return max(width / 2, (hole_d + fab.clearance_mm) / 2 + fab.min_wall_mm)


def _bond_boss(bond: list[Hole], fab: Fabrication) -> float:
    """Radius of the boss round a rocker's or link plate's joint: its bond pins' holes with wood round them."""
    return max(math.hypot(h.x, h.y) + (h.d + fab.clearance_mm) / 2 + fab.min_wall_mm for h in bond)


@dataclass(frozen=True)
class Keys:
    """How keyed parts sit on their D-shafts, and how gears' teeth sit on their hubs.

    Attributes:
        flat: Part id -> direction of its keyed hole's flat in the part's own frame (radians).
        reference: Axle id -> the keyed part it turns with (its flat is at that part's angle).
        phase: Gear id -> rotation of its teeth about its hub, so that meshing pairs interleave.
    """

    flat: dict[str, float]
    reference: dict[str, str]
    phase: dict[str, float]
    poses: Poses

    @property
    def d_shafts(self) -> set[str]:
        """Axles that are D-shafts: those a part is keyed to, and the crank shaft (its handle is keyed)."""
        return set(self.reference) | {CRANK_SHAFT}


def keys(mech: Mechanism) -> Keys:
    """The keyed holes' flats and the gears' tooth phases, from the kinematic model at crank angle 0.

    Every keyed part on a D-shaft has its flat where the shaft's is: the shaft turns with its first keyed
    part, and each other part's hole is cut at the angle between them. A gear's teeth are turned about its
    hub so that at the mesh one gear's tooth points at the other's gap (the kinematic model keeps them so
    at every angle: equal gears, ratio -1 about axles fixed in one carrier).
    """
    poses = simulate(mech, np.zeros(1))
    flat: dict[str, float] = {}
    reference: dict[str, str] = {}
    two_pi = 2 * math.pi
    for p in mech.parts:
        if p.limb is None or p.axle is None or not keyed(p):
            continue
        if p.axle not in reference:
            reference[p.axle] = p.id
        ref = mech.part(reference[p.axle])
        flat[p.id] = float((frame_angle(poses, ref)[0] - frame_angle(poses, p)[0]) % two_pi)
    phase: dict[str, float] = {}
    for j in mech.joints_of(Mesh):
        a, b = mech.part(j.parent), mech.part(j.child)
        ca, cb = poses.part_center[a.id][0], poses.part_center[b.id][0]
        beta = math.atan2(cb[1] - ca[1], cb[0] - ca[0])
        # Gear a: a tooth centre (on +x of its outline) towards b; gear b: a gap towards a.
        pa, pb = two_pi / a.teeth, two_pi / b.teeth
        phase[a.id] = float((beta - poses.part_angle[a.id][0]) % pa)
        phase[b.id] = float((beta + math.pi - poses.part_angle[b.id][0] - pb / 2) % pb)
    return Keys(flat, reference, phase, poses)


def timing(mech: Mechanism, poses: Poses) -> dict[str, list[tuple[float, bool]]]:
    """Where each gear's engraved timing marks point, in its own frame: ``(angle, arrow)`` per mark.

    At crank angle 0 (the handle pointing forward) the two gears of every meshing pair have a mark on the
    line between their centres, facing each other (a tooth of one, a gap of the other: :func:`keys`), and
    every module's input gear D has an arrow pointing up (the root module's first: the next module's carrier
    is where the first puts it); so each module's phase is set by turning its gear D until the arrow points
    up before its pulley's set screw is tightened, and every mesh by lining up the marks.
    """
    out: dict[str, list[tuple[float, bool]]] = {}
    for j in mech.joints_of(Mesh):
        a, b = mech.part(j.parent), mech.part(j.child)
        ca, cb = poses.part_center[a.id][0], poses.part_center[b.id][0]
        beta = math.atan2(cb[1] - ca[1], cb[0] - ca[0])
        out.setdefault(a.id, []).append((float((beta - poses.part_angle[a.id][0]) % (2 * math.pi)), False))
        out.setdefault(b.id, []).append((float((beta + math.pi - poses.part_angle[b.id][0]) % (2 * math.pi)), False))
    for limb in mech.limbs:
        up = _up_in_plane(limb)
        for module in limb.modules:
            drive = mech.get_part(f"{limb.name}/{module}/D")
            if isinstance(drive, SpurGear):
                out.setdefault(drive.id, []).append((float((up - poses.part_angle[drive.id][0]) % (2 * math.pi)),
                                                     True))
    return out


def laser_profiles(mech: Mechanism, fab: Fabrication, key: Keys | None = None,
                   only: set[str] | None = None) -> dict[str, Profile]:
    """2D profiles of every laser-cut part (or ``only`` these), by part id (keyed holes and gear teeth as
    :func:`keys` sets)."""
    key = key or keys(mech)
    gear_marks = timing(mech, key.poses)
    out: dict[str, Profile] = {}
    pin = fab.pin_diameter_mm
    w = fab.bar_width_mm
    for p in mech.parts_of(LaserPart):
        pid = p.id
        if only is not None and pid not in only:
            continue
        axle_d = _axle_diameter(mech, p)
        if isinstance(p, SpurGear):
            spec = GearSpec(p.teeth, p.module_mm, p.thickness_mm, fab.pressure_angle_deg, fab.backlash_mm)
            ph = key.phase.get(pid, 0.0)
            c, s = math.cos(ph), math.sin(ph)
            pts = gear_outline(spec)
            r0 = (axle_d + fab.clearance_mm) / 2 + 1.5
            r1 = float(p.module_mm) * (p.teeth / 2 - 1.25) - 1.0  # inside the root circle
            marks = tuple(timing_mark(a, r0, r1, arrow) for a, arrow in gear_marks.get(pid, ()) if r1 > r0 + 1.0)
            # A knee gear is bonded to its link plate by pins through both (holes beside its bore).
            out[pid] = Profile(pid, [(float(c * x - s * y), float(s * x + c * y), 0.0) for x, y in pts],
                               (Hole(0.0, 0.0, axle_d, keyed=keyed(p), angle=key.flat.get(pid, 0.0)),
                                *_pin_holes(mech, p, key.poses)), "gear", True, f"{pid} z{p.teeth}", marks=marks)
        elif isinstance(p, CamPlate):
            out[pid] = _cam_plate(mech, p, fab, key)
        elif isinstance(p, Follower):
            out[pid] = _follower(mech, p, fab, key, gear_marks.get(pid, ()))
        elif isinstance(p, LinkPlate):
            out[pid] = _link_plate(mech, p, fab, _pin_holes(mech, p, key.poses), _reaching_pins(mech, p, key.poses))
        elif isinstance(p, CrankBar):
            L = float(p.length_mm)
            holes = [Hole(0.0, 0.0, axle_d, keyed=True, angle=key.flat.get(pid, 0.0)), Hole(L, 0.0, pin)]
            out[pid] = hull_of_circles(pid, [(0.0, 0.0, _boss(axle_d, w, fab)), (L, 0.0, _boss(pin, w, fab))],
                                       holes, "bar")
        elif isinstance(p, RockerBar):
            L = float(p.length_mm)
            bond = _pin_holes(mech, p, key.poses)
            hub = _bond_boss(bond, fab) if bond else _boss(axle_d, w, fab)
            # A rod of the plate bonded on it whose end bears on it: the rocker reaches over that end.
            caps = [(x, y, float(ax.diameter_mm) / 2 + CAP_MM) for ax in mech.parts_of(Axle, p.limb)
                    if pid in (ax.ends_on or ()) for x, y in to_frame(key.poses, mech.part(f"{ax.carrier}/plate"), p,
                                                                        [tuple(ax.position_mm)])]
            # A bushing glued through it and the plate bonded on it (one laminate): a hole cut to its outside.
            sleeves = [Hole(x, y, float(q.outer_mm)) for q in mech.parts_of(Spacer, p.limb) if pid in (q.through or ())
                       for ax in (mech.part(q.axle),)
                       for x, y in to_frame(key.poses, mech.part(f"{ax.carrier}/plate"), p, [tuple(ax.position_mm)])]
            caps += [(h.x, h.y, _boss(h.d, 0.0, fab)) for h in sleeves]
            # Each boss is a lobe from the hub, not one hull round all: that hull swept over the next pivot's
            # retainer where a sleeve stood beside the bar (seen on a tilted upper arm).
            out[pid] = union_of_hulls(pid, [[(0.0, 0.0, hub), (L, 0.0, _boss(pin, w, fab))]]
                                      + [[(0.0, 0.0, hub), c] for c in caps],
                                      [Hole(0.0, 0.0, axle_d), Hole(L, 0.0, pin)] + bond + sleeves, "bar")
        elif isinstance(p, CouplerBar):
            L = float(p.length_mm)
            out[pid] = hull_of_circles(pid, [(0.0, 0.0, _boss(pin, w, fab)), (L, 0.0, _boss(pin, w, fab))],
                                       [Hole(0.0, 0.0, pin), Hole(L, 0.0, pin)], "bar")
        elif isinstance(p, CrankHandle):
            L = float(p.length_mm)
            out[pid] = bar(pid, L, float(p.width_mm), [Hole(0.0, 0.0, 5.0, keyed=True), Hole(L, 0.0, 5.0)])
        elif isinstance(p, BasePlate):
            out[pid] = _base_profile(p)
        elif isinstance(p, BearingPlate):
            out[pid] = _bearing_plate(mech, p, fab)
    for limb in mech.limbs:
        if only is None or f"{limb.name}/body_plate" in only:
            out[f"{limb.name}/body_plate"] = _body_plate(mech, limb, fab)
    return out


CAM_PATH_POINTS = 360  # points round a cam's track (some 0.6 mm apart: a chord sags under 0.01 mm on its curves)


def track_path(mech: Mechanism, plate: CamPlate) -> tuple[Cam, np.ndarray, float]:
    """A cam plate's joint, the roller's path in the cam's own frame (counter-clockwise points) and the offset
    from it to either edge of the track (the roller's radius and half its running clearance)."""
    j = next(q for q in mech.joints_of(Cam) if q.parent == plate.track)
    inner, fol, roller = mech.part(j.parent), mech.part(j.child), mech.part(j.roller)
    theta = np.linspace(0.0, 2 * math.pi, CAM_PATH_POINTS, endpoint=False)
    path = track_pitch_curve(j.series, np.asarray(fol.position_mm, float) - np.asarray(inner.position_mm, float),
                             float(j.arm_mm), theta)
    if contour_area([(float(x), float(y), 0.0) for x, y in path]) < 0:
        path = path[::-1]
    return j, path, float(roller.outer_mm) / 2 + float(j.running_mm) / 2


def _disc(r: float, n: int = 90) -> list[tuple[float, float, float]]:  # a 42 mm disc: chords sag 0.03 mm
    return [(r * math.cos(a), r * math.sin(a), 0.0) for a in np.linspace(0, 2 * math.pi, n, endpoint=False)]


def _cam_plate(mech: Mechanism, p: CamPlate, fab: Fabrication, key: Keys) -> Profile:
    """A piece of a cam's closed track: the inner cam (the roller's path offset inwards, keyed on its axle), the
    ring (a disc with the path offset outwards cut out of it) or the back disc (keyed) they are glued on."""
    _j, path, off = track_path(mech, p)
    axle_d = _axle_diameter(mech, mech.part(p.track))
    bore = (Hole(0.0, 0.0, axle_d, keyed=True, angle=key.flat.get(p.id, 0.0)),)
    label = f"{p.id} ({p.role})"
    if p.role == "inner":
        edge = offset_polygon(path, -off)
        return Profile(p.id, [(float(x), float(y), 0.0) for x, y in edge], bore, "cam", True, label)
    outline = _disc(float(p.radius_mm))
    pins = tuple(_pin_holes(mech, p, key.poses))  # the ring is pinned to the back disc
    if p.role == "ring":
        cut = offset_polygon(path, off)
        return Profile(p.id, outline, pins, "cam", True, label,
                       cutouts=(tuple((float(x), float(y)) for x, y in cut),))
    return Profile(p.id, outline, bore + pins, "cam", True, label)


def _follower(mech: Mechanism, p: Follower, fab: Fabrication, key: Keys,
              marks: tuple[tuple[float, bool], ...]) -> Profile:
    """A cam module's follower: its gear (teeth turned to mesh with the knee gear) and an arm along +x to the
    roller's pin, one outline (the union of two shapes star-shaped about the axle, traced by angle), a keyed
    bore and the pin's hole."""
    spec = GearSpec(p.teeth, p.module_mm, p.thickness_mm, fab.pressure_angle_deg, fab.backlash_mm)
    ph = key.phase.get(p.id, 0.0)
    c, s = math.cos(ph), math.sin(ph)
    gear = np.array([(c * x - s * y, s * x + c * y) for x, y in gear_outline(spec)])
    L, half = float(p.arm_mm), float(p.width_mm) / 2
    pin = fab.pin_diameter_mm
    end = max(half, _boss(pin, 0.0, fab))
    arm = np.array([(x, y) for x, y, _ in hull_of_circles("arm", [(0.0, 0.0, half), (L, 0.0, end)], []).outer])
    tip = float(p.pitch_radius_mm + p.module_mm)
    from solver.mechanism.build import _capsule_distance

    n = gear.shape[0]
    outside = _capsule_distance(gear, np.zeros((n, 2)), np.tile([L, 0.0], (n, 1)), half, end) > 0
    pts = np.concatenate([gear[outside], arm[np.hypot(arm[:, 0], arm[:, 1]) > tip]])
    pts = pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))]
    axle_d = _axle_diameter(mech, p)
    r0 = (axle_d + fab.clearance_mm) / 2 + 1.5
    r1 = float(p.module_mm) * (p.teeth / 2 - 1.25) - 1.0
    engraved = tuple(timing_mark(a, r0, r1, arrow) for a, arrow in marks if r1 > r0 + 1.0)
    holes = (Hole(0.0, 0.0, axle_d, keyed=True, angle=key.flat.get(p.id, 0.0)), Hole(L, 0.0, pin))
    return Profile(p.id, [(float(x), float(y), 0.0) for x, y in pts], holes, "gear", True, f"{p.id} z{p.teeth}",
                   marks=engraved)


def _base_profile(p: BasePlate) -> Profile:
    """The stand's base: a rectangle with a slot for each tab of the feet and a hole for each post."""
    X, Y = (float(v) for v in p.size_mm)
    holes = tuple(Hole(float(x), float(y), float(d)) for x, y, d in (p.holes_mm or ()))
    return Profile(p.id, [(0.0, 0.0, 0.0), (X, 0.0, 0.0), (X, Y, 0.0), (0.0, Y, 0.0)], holes, "plate", True, p.id,
                   tuple(tuple(float(v) for v in sl) for sl in p.slots_mm))


def frame_profiles(mech: Mechanism, fab: Fabrication) -> dict[str, Profile]:
    """The profiles the frame shapes: every body plate (its tie rods' holes, its foot), the bearing plates,
    the base, and the link plates and rockers a bushing is glued in (their holes cut to its outside)."""
    out = {f"{lb.name}/body_plate": _body_plate(mech, lb, fab) for lb in mech.limbs}
    out.update({b.id: _base_profile(b) for b in mech.parts_of(BasePlate)})
    out.update({b.id: _bearing_plate(mech, b, fab) for b in mech.parts_of(BearingPlate)})
    holders = {h for q in mech.parts_of(Spacer) if q.in_plate for h in (q.in_plate, *(q.through or ()))}
    # A fixed root plate on the body plate: the sleeve passes through it into the body plate.
    holders |= {f"{c}/plate" for q in mech.parts_of(Spacer) if q.in_plate
                for c in (mech.part(q.axle).carrier,) if c != "body"}
    holders = {h for h in holders if mech.get_part(h) is not None} - set(out)
    if holders:
        out.update(laser_profiles(mech, fab, only=holders))
    return out


def _bearing_plate(mech: Mechanism, p: BearingPlate, fab: Fabrication) -> Profile:
    """A bearing plate: round its axles, the crank shaft and the tie rods, a hole for each."""
    limb = mech.limb(p.limb)
    centers, holes = [], []
    for aid in p.axles:
        ax = mech.part(aid)
        x, y = (float(v) for v in ax.position_mm)
        centers.append((x, y))
        holes.append(Hole(x, y, float(ax.diameter_mm)))
    if p.crank is not False:  # a mitre bracket carries only its output axle
        tx, ty = crank_trace(mech, limb)
        centers.append((tx, ty))
        holes.append(Hole(tx, ty, float(mech.part(CRANK_SHAFT).diameter_mm)))
    for rod in mech.parts_of(TieRod):
        if p.id in rod.plates:
            x, y = _plane_coords(limb, np.asarray(rod.start_mm, dtype=float))
            centers.append((x, y))
            holes.append(Hole(x, y, float(rod.diameter_mm)))
    # A coronal limb's mitre bracket stands on the base on a foot of its own, like its body plate.
    side = next(((b, (y0, y1)) for b in mech.parts_of(BasePlate) for g, y0, y1 in (b.side_feet or ()) if g == p.id),
                None)
    if side is not None:
        return _standing_plate(p.id, limb, centers, fab.plate_margin_mm, holes, side[0],
                               float(mech.sheet.thickness_mm), side[1], np.asarray(mech.crank.axis, dtype=float),
                               strut=(fab.strut_mm, fab.strut_fillet_mm))
    prof = hull_plate(p.id, centers, fab.plate_margin_mm, holes)
    if p.head_mm is None:
        return prof
    # The figure's head on a spine (the legs' midline laminate): the plate's outline joined to them.
    import manifold3d as m3

    x0, y0, x1, y1, d, w = (float(v) for v in p.head_mm)

    def disc(x: float, y: float, r: float) -> Any:
        return m3.CrossSection.circle(r, 64).translate((x, y))

    spine = m3.CrossSection.batch_hull([disc(x0, y0, w / 2), disc(x1, y1, w / 2)])
    union = m3.CrossSection([[(x, y) for x, y, _ in prof.outer]]) + spine + disc(x1, y1, d / 2)
    outer = max(([(float(x), float(y), 0.0) for x, y in q] for q in union.to_polygons()),
                key=lambda c: abs(contour_area(c)))
    if contour_area(outer) < 0:
        outer = outer[::-1]
    return dataclasses.replace(prof, outer=outer, polygon=True)


def frame_instances(mech: Mechanism, fab: Fabrication, n: int) -> list[Instance]:
    """The body plates and the frame's parts alone, for ``n`` sampled angles (they do not move)."""
    profiles = frame_profiles(mech, fab)
    return _body_plate_instances(mech, fab, profiles, n) + _frame_instances(mech, fab, profiles, n)


def body_plate_instances(mech: Mechanism, fab: Fabrication, n: int, ids: set[str]) -> list[Instance]:
    """Just these body plates' instances (after their holes changed: a bushing glued in), as
    :func:`frame_instances` makes them."""
    return _body_plate_instances(mech, fab, frame_profiles(mech, fab), n, ids) if ids else []


def _body_plate_instances(mech: Mechanism, fab: Fabrication, profiles: dict[str, Profile], n: int,
                          only: set[str] | None = None) -> list[Instance]:
    """The body plates and the bearing plates (they stand still, in their limb's plane); with ``only``, just
    the body plates named there."""
    T = float(mech.sheet.thickness_mm)
    out = []
    for limb in mech.limbs:
        pid = f"{limb.name}/body_plate"
        if only is not None and pid not in only:
            continue
        solid = profile_solid(profiles[pid], T, 0.0, fab.clearance_mm)
        out.append(Instance(pid, limb.name, "body", "body_plate", solid,
                            _frames(limb, np.zeros((n, 2)), np.zeros(n), 0.0, T), (0.0, T), None))
    for b in mech.parts_of(BearingPlate) if only is None else ():
        z0 = float(b.z_mm[0])
        solid = profile_solid(profiles[b.id], T, 0.0, fab.clearance_mm)
        out.append(Instance(b.id, b.limb, "body", b.kind, solid,
                            _frames(mech.limb(b.limb), np.zeros((n, 2)), np.zeros(n), z0, T), (z0, z0 + T), None))
    return out


def _pin_holes(mech: Mechanism, p: Part, poses: Poses) -> list[Hole]:
    """Holes for the pins of a bond through ``p`` (a rocker and its link plate), in ``p``'s frame."""
    holes = []
    for pin in mech.parts_of(Pin, p.limb):
        if pin.fit == "bond" and p.id in pin.joins:
            src = mech.part(pin.joins[0])
            for x, y in to_frame(poses, src, p, [tuple(a) for a in pin.at_mm]):
                holes.append(Hole(x, y, float(pin.diameter_mm)))
    return holes


def _reaching_pins(mech: Mechanism, p: LinkPlate, poses: Poses) -> list[tuple[float, float, float]]:
    """Pins that reach on into ``p`` (a rocker's pivot pin into the plate bonded on it): (x, y, d) in its frame."""
    out = []
    for pin in mech.parts_of(Pin, p.limb):
        if pin.reaches == p.id:
            src = mech.part(pin.joins[0])
            out += [(x, y, float(pin.diameter_mm)) for x, y in to_frame(poses, src, p, [tuple(a) for a in pin.at_mm])]
    return out


def _link_plate(mech: Mechanism, p: LinkPlate, fab: Fabrication, bond: list[Hole] | None = None,
                reaching: list[tuple[float, float, float]] = ()) -> Profile:
    """A link plate along +x from its joint: holes for every axle fixed in it, a boss for the bond pins, a hole
    for each of its rocker's pins that reaches into it."""
    L = float(p.length_mm)
    half = float(p.width_mm) / 2  # the mechanism's width (Fabrication.plate_width_mm): what its clearances assume
    # Bond pins at its joint (to its rocker, or to the plate it is fixed on) share one boss there; pins at its
    # far end (a fixed forearm's plate bonded on it) each get wood round them.
    near = [h for h in bond or [] if math.hypot(h.x, h.y) < L / 2]
    far = [h for h in bond or [] if math.hypot(h.x, h.y) >= L / 2]
    circles = [(0.0, 0.0, _bond_boss(near, fab) if near else half), (L, 0.0, half)]
    circles += [(h.x, h.y, (h.d + fab.clearance_mm) / 2 + fab.min_wall_mm) for h in far]
    # An axle's bushing is glued into the plate (or passes through it into the body plate under a fixed root
    # plate): its hole is cut to the bushing's outside.
    bushes = {q.axle: float(q.outer_mm) for q in mech.parts_of(Spacer, p.limb) if q.in_plate and q.z_mm is not None
              and float(q.z_mm[0]) < float(p.z_mm[1]) - 1e-6 and float(q.z_mm[1]) > float(p.z_mm[0]) + 1e-6}
    at_joint = next((q.id for q in mech.parts_of(Axle) if q.carrier == p.link and q.position_mm is not None
                     and math.hypot(*q.position_mm) < 1e-6), p.axle)
    holes = [Hole(0.0, 0.0, bushes.get(at_joint, _axle_diameter(mech, p)))] + list(bond or [])
    for q in mech.parts_of(Axle):
        if q.carrier == p.link:
            x, y = q.position_mm
            if math.hypot(x, y) < 1e-6:
                continue  # the link's own joint (already a hole)
            holes.append(Hole(float(x), float(y), bushes.get(q.id, float(q.diameter_mm))))
            circles.append((float(x), float(y), half))
    # A pin reaching into the plate: a hole with wood round it (the plate grows a boss there if it must).
    circles += [(x, y, _boss(d, 0.0, fab)) for x, y, d in reaching]
    return hull_of_circles(p.id, circles, holes + [Hole(x, y, d) for x, y, d in reaching], "plate")


def _body_plate(mech: Mechanism, limb: Limb, fab: Fabrication) -> Profile:
    """The plate on the body carrying a limb's root module, its joint and the crank's drive."""
    centers = [(0.0, 0.0)]
    holes = []
    # An axle's bushing is glued into the plate: its hole is cut to the bushing's outside.
    bushes = {q.axle: float(q.outer_mm) for q in mech.parts_of(Spacer, limb.name) if q.in_plate}
    # A fixed root bone's link plate lies on the body plate, fixed at its angle about the joint: the axles in
    # it pass through the body plate too (their stops are below it).
    on_body = {j.child: float(j.offset_rad) for j in mech.joints_of(Rigid) if j.parent == "body"}

    def turned(x: float, y: float, t: float) -> tuple[float, float]:  # a fixed root plate's point, in the body's
        return x * math.cos(t) - y * math.sin(t), x * math.sin(t) + y * math.cos(t)

    for q in mech.parts_of(Axle, limb.name):
        if q.carrier == "body" or q.carrier in on_body:
            x, y = (float(v) for v in q.position_mm)
            if q.carrier != "body":
                x, y = turned(x, y, on_body[q.carrier])
            centers.append((x, y))
            holes.append(Hole(x, y, bushes.get(q.id, float(q.diameter_mm))))
    # A fixed root plate with no module on it is pinned to the body plate beside the joint.
    for pin in mech.parts_of(Pin, limb.name):
        if pin.fit == "bond" and f"{limb.name}/body_plate" in pin.joins:
            t = on_body.get(mech.part(pin.joins[0]).link, 0.0)
            for x, y in pin.at_mm:
                x, y = turned(float(x), float(y), t)
                centers.append((x, y))
                holes.append(Hole(x, y, float(pin.diameter_mm)))
    tx, ty = crank_trace(mech, limb)
    if not any(math.hypot(h.x - tx, h.y - ty) < 1e-6 for h in holes):  # a mitre pair's output axle is there
        centers.append((tx, ty))
        holes.append(Hole(tx, ty, 5.0))
    if not any(math.hypot(h.x, h.y) < 1e-6 for h in holes):
        holes.append(Hole(0.0, 0.0, 5.0))
    for rod in mech.parts_of(TieRod):  # the frame's tie rods pass through it
        if f"{limb.name}/body_plate" in rod.plates:
            x, y = _plane_coords(limb, np.asarray(rod.start_mm, dtype=float))
            centers.append((x, y))
            holes.append(Hole(x, y, float(rod.diameter_mm)))
    # The plate reaches round each gear D's index mark (just outside its teeth, straight up).
    centers += [((x0 + x1) / 2, (y0 + y1) / 2) for (x0, y0), (x1, y1) in _index_ends(mech, limb)]
    name = f"{limb.name}/body_plate"
    # An idler's stud slides in a slot: the plate reaches round both its ends.
    slots = tuple((float(a[0]), float(a[1]), float(b[0]), float(b[1]), float(q.diameter_mm))
                  for q in mech.parts_of(Stud, limb.name) if name in q.plates for a, b in (q.slot_mm,))
    centers += [(x0, y0) for x0, y0, _, _, _ in slots] + [(x1, y1) for _, _, x1, y1, _ in slots]
    base = next((b for b in mech.parts_of(BasePlate) if limb.name in b.feet), None)
    side = next(((b, (y0, y1)) for b in mech.parts_of(BasePlate) for g, y0, y1 in (b.side_feet or ())
                 if g == limb.name), None)
    if base is not None:
        prof = _standing_plate(name, limb, centers, fab.plate_margin_mm, holes, base, float(mech.sheet.thickness_mm),
                               strut=(fab.strut_mm, fab.strut_fillet_mm))
    elif side is not None:  # an upright plate across the body: its foot runs along the crank's axis
        prof = _standing_plate(name, limb, centers, fab.plate_margin_mm, holes, side[0],
                               float(mech.sheet.thickness_mm), side[1], np.asarray(mech.crank.axis, dtype=float),
                               strut=(fab.strut_mm, fab.strut_fillet_mm))
    else:
        prof = hull_plate(name, centers, fab.plate_margin_mm, holes)
    return dataclasses.replace(prof, marks=prof.marks + _index_marks(mech, limb, prof), long_holes=slots)


INDEX_GAP_MM = 1.0  # a body plate's index mark starts this far outside its gear's tip circle
INDEX_LENGTH_MM = 3.0


def _index_marks(mech: Mechanism, limb: Limb, prof: Profile) -> tuple[tuple[tuple[float, float], ...], ...]:
    """Engraved index marks on a body plate: one just outside each body-carried gear D, straight up.

    At crank angle 0 the gear's arrow (:func:`timing`) points at it, so the phase is set on a mark rather than
    by eye. A mark that would leave the plate or run into a hole (1 mm margin) is left out.
    """
    outline = contour_points(prof.outer)
    up = _up_in_plane(limb)
    out = []
    for ends in _index_ends(mech, limb):
        x0, y0 = ends[0]
        mark = tuple((x0 + x, y0 + y) for x, y in timing_mark(up, 0.0, INDEX_LENGTH_MM))
        inside = all(point_in_polygon(outline, x, y) for x, y in ends) and bool(
            np.all(edge_distance(np.asarray(ends, dtype=float), outline[:, :2]) >= 1.0))
        clear = all(math.hypot(x - h.x, y - h.y) >= h.d / 2 + 1.0 for h in prof.holes for x, y in ends)
        if inside and clear:
            out.append(mark)
    return tuple(out)


def _up_in_plane(limb: Limb) -> float:
    """The in-plane angle (radians, from ``e1``) of straight up, as seen in the limb's plane."""
    return math.atan2(float(UP @ np.asarray(limb.e2, dtype=float)), float(UP @ np.asarray(limb.e1, dtype=float)))


def body_axle_drives(mech: Mechanism, limb: Limb) -> list[tuple[SpurGear, Axle]]:
    """Each module's gear D of ``limb`` that turns on an axle the body carries, with that axle (these get an
    index mark on the body plate)."""
    out = []
    for module in limb.modules:
        gear = mech.get_part(f"{limb.name}/{module}/D")
        axle = mech.get_part(getattr(gear, "axle", None) or "")
        if isinstance(gear, SpurGear) and isinstance(axle, Axle) and axle.carrier == "body":
            out.append((gear, axle))
    return out


def _index_ends(mech: Mechanism, limb: Limb) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Inner and outer end of the index mark of each body-carried gear D of ``limb``, in plate coordinates."""
    up = _up_in_plane(limb)
    out = []
    for gear, axle in body_axle_drives(mech, limb):
        cx, cy = (float(v) for v in axle.position_mm)
        r0 = float(gear.module_mm) * (gear.teeth / 2 + 1) + INDEX_GAP_MM
        out.append(tuple((cx + r * math.cos(up), cy + r * math.sin(up)) for r in (r0, r0 + INDEX_LENGTH_MM)))
    return out


def _standing_plate(name: str, limb: Limb, centers: list[tuple[float, float]], margin: float, holes: list[Hole],
                    base: BasePlate, T: float, span: tuple[float, float] | None = None,
                    along: np.ndarray | None = None, *, strut: tuple[float, float]) -> Profile:
    """A body plate grown down to the base: a foot on the base's top with a tab into each of its slots.

    The foot spans ``base.foot_mm`` along the base's ``x_dir``, or ``span`` along ``along`` (in the base's
    frame: an upright plate across the body, whose foot runs along the crank's axis). The plate round its holes
    stands on a strut (``strut``: its width where it meets the plate, widening to the foot's on the base, and
    the radius its inner corners are rounded to; :class:`Fabrication`'s ``strut_mm`` and ``strut_fillet_mm``)
    rather than on the hull of both, so the limbs beside it are seen and the figure reads as one.
    """

    corner = np.asarray(base.corner_mm, dtype=float)
    ea = np.asarray(base.x_dir, dtype=float) if along is None else along

    from cadgen.frame import FOOT_HEIGHT_MM, SEAT_GAP_MM, _tabs

    def at(a: float, h: float) -> np.ndarray:  # a point of the foot's plane, ``h`` above where it stands
        return np.asarray(_plane_coords(limb, corner + a * ea + (T + SEAT_GAP_MM + h) * UP))

    f0, f1 = (float(v) for v in (base.foot_mm if span is None else span))

    pts = [(cx + margin * math.cos(t), cy + margin * math.sin(t))
           for cx, cy in centers for t in np.linspace(0, 2 * np.pi, 24, endpoint=False)]
    bottom = [at(f0, 0.0), at(f1, 0.0)]
    foot = [tuple(bottom[0]), tuple(bottom[1]), tuple(at(f1, FOOT_HEIGHT_MM)), tuple(at(f0, FOOT_HEIGHT_MM))]
    hull = _strut_outline(np.array(pts), np.array(foot), (at((f0 + f1) / 2, 0.0), at((f0 + f1) / 2, 1.0),
                                                          at((f0 + f1) / 2 + 1.0, 0.0)), *strut)
    if hull is None:  # no strut fits under the plate (it lies beside its foot): the hull of both
        hull = [tuple(v) for v in convex_hull(np.array(pts + foot))]
    k = next(i for i, v in enumerate(hull) if np.hypot(*(np.asarray(v) - bottom[0])) < 1e-6)
    n = len(hull)
    # The bottom edge runs from one foot corner to the other; the tabs hang below it, in the order met.
    forward = np.hypot(*(np.asarray(hull[(k + 1) % n]) - bottom[1])) < 1e-6
    tabs = _tabs((f0, f1)) if forward else [(t1, t0) for t0, t1 in reversed(_tabs((f0, f1)))]
    notch = []
    for t0, t1 in tabs:
        # A tab as deep as the base, less the seat's gap twice: flush with its underside, not through it.
        depth = -(T - SEAT_GAP_MM)
        notch += [tuple(at(t0, 0.0)), tuple(at(t0, depth)), tuple(at(t1, depth)), tuple(at(t1, 0.0))]
    start = k if forward else (k - 1) % n  # the edge's first vertex in the hull's order
    outer = hull[:start + 1] + notch + hull[start + 1:]
    return Profile(name, [(float(x), float(y), 0.0) for x, y in outer], tuple(holes), "plate", True, name)


def _strut_outline(pts: np.ndarray, foot: np.ndarray, frame: tuple[np.ndarray, np.ndarray, np.ndarray],
                   width: float, fillet: float) -> list[tuple[float, float]] | None:
    """The hull of ``pts`` on a strut down to the ``foot`` rectangle (its four corners, the bottom edge first),
    counter-clockwise, the foot's bottom corners exactly; None when no strut of ``width`` reaches the hull.

    ``frame`` is the foot's centre on the base and the points one unit above it and one along it (the strut is
    ``width`` wide about the foot's centre line, from the base up through the hull).
    """
    import manifold3d


    o, up, side = frame
    u, a = (up - o) / np.linalg.norm(up - o), (side - o) / np.linalg.norm(side - o)
    nz = manifold3d.FillRule.NonZero  # the band's corners may run either way round in the plate's coordinates
    plate = manifold3d.CrossSection([convex_hull(pts)], nz)
    top = float(max((p - o) @ u for p in pts)) + 1.0
    band = manifold3d.CrossSection([np.array([o + s * width / 2 * a + h * u for s, h in
                                              ((-1, 0.0), (1, 0.0), (1, top), (-1, top))])], nz)
    under = (plate ^ band).to_polygons()
    if not under or sum(len(q) for q in under) < 3:
        return None
    strut = manifold3d.CrossSection([convex_hull(np.concatenate([foot] + [np.asarray(q) for q in under]))], nz)
    # Closing (out, then in) rounds the inner corners where the strut meets the plate; the outer ones stay.
    whole = (plate + strut).offset(fillet, manifold3d.JoinType.Round, circular_segments=32).offset(
        -fillet, manifold3d.JoinType.Round, circular_segments=32).simplify(0.01)
    rings = whole.to_polygons()
    if len(rings) != 1:
        return None
    ring = [tuple(map(float, v)) for v in rings[0]]
    # The foot's bottom corners exactly (the offsets move them by rounding): the tabs are cut between them.
    corners = [(float(c[0]), float(c[1])) for c in foot[:2]]
    for c in corners:
        k = int(np.argmin([math.hypot(x - c[0], y - c[1]) for x, y in ring]))
        if math.hypot(ring[k][0] - c[0], ring[k][1] - c[1]) > 0.5:
            return None
        ring[k] = c
    # A vertex the rounding left beside a corner could fold the outline over it once the corner is moved back.
    return [v for v in ring if v in corners or min(math.hypot(v[0] - c[0], v[1] - c[1]) for c in corners) > 1.0]


def profile_solid(profile: Profile, thickness: float, kerf: float = 0.0, clearance: float = 0.0) -> bd.Part:
    """Extrude a profile (contours as lines and arcs) by ``thickness`` along +z.

    The face is made and extruded by OCC directly (build123d's face repairs it first, which took most of the
    time of a build's solids); each hole's wire is laid against the outline, which way round the contour runs.
    """
    from OCP.TopoDS import TopoDS

    contours = profile.contours(kerf, clearance)
    wires = [_contour_wire(c) for c in contours]
    sense = contour_area(contours[0]) > 0
    # A hole's wire runs against the outline's (each wire runs as its contour does).
    holes = [TopoDS.Wire_s(w.wrapped.Reversed()) if (contour_area(c) > 0) == sense else w.wrapped
             for c, w in zip(contours[1:], wires[1:])]
    return _face_prism(wires[0].wrapped, holes, thickness)


def _contour_wire(c: Contour) -> bd.Wire:
    """A contour's lines and arcs as one wire, running as the contour does."""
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
            edges.append(bd.Edge.make_three_point_arc((x0, y0), _arc_mid(x0, y0, x1, y1, b), (x1, y1)))
    return bd.Wire(edges)


def _face_prism(outer: Any, holes: list[Any], thickness: float) -> bd.Part:
    """The planar face of an outline wire and hole wires (each already running against it) extruded from
    z = 0 to ``thickness``, by OCC directly."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Vec

    maker = BRepBuilderAPI_MakeFace(outer, True)
    for w in holes:
        maker.Add(w)
    face = maker.Face()
    solid = bd.Solid(BRepPrimAPI_MakePrism(face, gp_Vec(0.0, 0.0, float(thickness))).Shape())
    if solid.volume < 0:  # a clockwise outline gives a prism turned inside out: the other way up
        solid = bd.Solid(BRepPrimAPI_MakePrism(face.Reversed(), gp_Vec(0.0, 0.0, float(thickness))).Shape())
    return bd.Part([solid])


def gear_part(spec: GearSpec, hole: Hole, clearance: float, phase: float = 0.0) -> bd.Part:
    """A gear solid with its bore (round, or D-shaped when keyed), its teeth turned by ``phase`` (radians).

    The gear's outline (turned) and the bore's make one face, extruded: a fifth of the time of cutting the
    bore out of the toothed solid, and the same solid (a test compares the two).
    """
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.TopoDS import TopoDS

    outer, full = _gear_wire(spec)
    if phase:
        outer = outer.rotate(bd.Axis.Z, math.degrees(phase))
    inner = _contour_wire(Profile("bore", [(0, 0, 0)], (hole,), "hole").contours(0.0, clearance)[1]).wrapped
    # A hole's wire runs against the outline's; which way the gear's outline runs is not fixed: the right one
    # leaves a face smaller than the outline's.
    for w in (inner, TopoDS.Wire_s(inner.Reversed())):
        maker = BRepBuilderAPI_MakeFace(outer.wrapped, True)
        maker.Add(w)
        if bd.Face(maker.Face()).area < full:
            return _face_prism(outer.wrapped, [w], spec.thickness_mm)
    raise InfeasibleDesignError(f"a gear's bore ({hole.d:g} mm) does not fit inside its {spec.teeth} teeth")


@lru_cache(maxsize=64)
def _gear_wire(spec: GearSpec) -> tuple[bd.Wire, float]:
    """The gear's outline at z = 0 (its bottom face's outer wire) and the area inside it."""
    face = gear_solid(spec).faces().sort_by(bd.Axis.Z)[0]
    return face.outer_wire(), float(face.area)


def axle_solid(diameter: float, length: float, d_shaft: bool = False) -> bd.Part:
    """A rod along +z from 0; a D-shaft has its flat (:data:`cadgen.profiles.D_FLAT` of the radius out) on +x."""
    r = diameter / 2
    if not d_shaft:
        return bd.Cylinder(r, length, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    # The D section extruded (no boolean: a shaft of each length costs one extrusion).
    half = math.acos(D_FLAT)
    p0 = (r * math.cos(half), r * math.sin(half))
    p1 = (p0[0], -p0[1])
    wire = bd.Wire([bd.Edge.make_three_point_arc(p0, (-r, 0.0), p1), bd.Edge.make_line(p1, p0)])
    return bd.extrude(bd.Face(wire), length, dir=(0, 0, 1))


def _ring_size(cat: Any, p: Part, axle_d: float) -> tuple[float, float]:
    """Outer and bore diameter of a collar or spacer: a collar's bore is a slip fit (its set screw holds it),
    a spacer washer's is ISO 7089's (an M5 washer has 5.3 mm), a sleeve's is its tube's, a ball bearing's its
    catalogue sizes (its inner ring a slip fit on the rod)."""
    rec = cat.get(p.catalog_id)
    if isinstance(p, Collar):
        return float(rec.outer_diameter_mm), axle_d + STOCK_BORE_ALLOWANCE_MM  # a collar or a push-on retainer
    if getattr(rec, "profile", None) == "tube":
        return float(rec.diameter_mm), float(rec.bore_mm)
    if isinstance(rec, Bearing):  # a ball bearing glued in as a bushing: drawn as its outer ring's size
        return float(rec.outer_diameter_mm), axle_d + STOCK_BORE_ALLOWANCE_MM
    return float(rec.head_diameter_mm), axle_d + 0.3


def _ring_solid(outer: float, bore: float, height: float) -> bd.Part:
    """A ring along +z from 0 (a collar as its body, the set screw left out; a washer; a sleeve)."""
    ring = bd.Cylinder(outer / 2, height, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    return ring - bd.Cylinder(bore / 2, 3 * height + 2)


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
    s -= bd.Cylinder(cat_part.bore_mm / 2 + STOCK_BORE_ALLOWANCE_MM / 2, 100)
    return s


def _idler_solid(rec) -> bd.Part:  # noqa: ANN001
    """A toothed idler: flange, toothed body (its outer cylinder, GT2: pitch diameter - 0.508 mm), flange; z
    from 0; the bearing's bore."""
    fl = 1.0
    body = rec.width_mm - 2 * fl
    od = rec.pitch_diameter_mm - 2 * GT2_LAND_MM
    s = bd.Cylinder(rec.flange_diameter_mm / 2, fl, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    s += bd.Pos(0, 0, fl) * bd.Cylinder(od / 2, body, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    s += bd.Pos(0, 0, fl + body) * bd.Cylinder(rec.flange_diameter_mm / 2, fl,
                                               align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    return s - bd.Cylinder(rec.bore_mm / 2 + STOCK_BORE_ALLOWANCE_MM / 2, 100)


GT2_LAND_MM = 0.254  # a GT2 pulley's outside is this far inside its pitch circle


def _belt_solid(c1: tuple[float, float], r1: float, c2: tuple[float, float], r2: float, width: float,
                land: float = 0.254, extra: tuple[tuple[float, float, float], ...] = ()) -> bd.Part:
    """A closed belt round two pulleys (and an idler: ``extra`` circles ``(x, y, r)``): the ring between two
    tangent hulls, in plane coordinates.

    ``r1``, ``r2`` are pitch radii. The belt's teeth sit in the pulleys' grooves, and neither is modelled:
    the ring's inside is the belt's land, ``land`` inside the pitch line, where it rests on the pulleys'
    outer diameter (GT2: pitch diameter minus 0.508 mm), with a hair of room so the fit is not an overlap.
    """
    n = 48

    def hull(d: float, outside: bool = False) -> bd.Face:
        # ``outside``: the polygon round each circle, not in it (its chords' sag, r (1 - cos(pi / n)), is 0.03
        # mm on a 48-tooth pulley: as much as the hair of room, and the belt's land cut into its pulley).
        grow = 1.0 / math.cos(math.pi / n) if outside else 1.0
        pts = []
        for (cx, cy), r in ((c1, r1 + d), (c2, r2 + d)) + tuple(((x, y), r + d) for x, y, r in extra):
            for a in np.linspace(0, 2 * np.pi, n, endpoint=False):
                pts.append((cx + grow * r * math.cos(a), cy + grow * r * math.sin(a)))

        h = convex_hull(np.array(pts))
        return bd.Face(bd.Wire.make_polygon([bd.Vector(x, y, 0) for x, y in h], close=True))

    ring = hull(0.63) - hull(-land + 0.03, outside=True)  # GT2: the belt's back is 0.63 mm outside the pitch line
    return bd.extrude(ring, width)


def _bevel_solid(g, side: int = -1, out_bore: float = 5.0, shaft_bore: float = 5.0) -> bd.Part:  # noqa: ANN001
    """A mitre pair as two 45-degree cones meeting at right angles, each with its hub (catalogue sizes).

    Frame: origin at the common apex, on the crank shaft, which runs along local y; the output gear
    on the local z axis (the plane normal), its back face a pitch radius out at z = r; the shaft's gear
    on the ``side`` (-1 or +1) of the apex along y, which sets the output's sense of rotation.
    """
    r = g.pitch_diameter_mm / 2
    fw = g.face_width_mm
    top = max(r - fw * math.sin(math.radians(45)), 0.5)
    cone = bd.Cone(top, r, fw, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MAX))  # base at z = 0
    # Each gear's hub (where its set screw grips the axle) stands on its back face, away from the apex.
    hub = bd.Cylinder(g.hub_diameter_mm / 2, g.hub_length_mm, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    gear = cone + hub
    out = gear.moved(bd.Location((0, 0, r)))
    # Base at y = side * r, narrowing towards the apex.
    shaft_gear = (bd.Rot(-90 * side, 0, 0) * gear).moved(bd.Location((0, side * r, 0)))
    # Bores: the output axle along z and the crank shaft along y (neither axis meets the other gear).
    long = 4 * r + 20
    out -= bd.Cylinder(out_bore / 2 + STOCK_BORE_ALLOWANCE_MM / 2, long)
    shaft_gear -= bd.Rot(90, 0, 0) * bd.Cylinder(shaft_bore / 2 + STOCK_BORE_ALLOWANCE_MM / 2, long)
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
        sections: For shafts (axles, pins): the round sections ``(x, y, radius)`` in its own frame.
    """

    id: str
    limb: str | None
    group: str
    kind: str
    solid: Any
    matrices: np.ndarray
    z_range: tuple[float, float] | None
    axle: str | None
    sections: tuple[tuple[float, float, float], ...] = ()


def _frames(limb: Limb, uv: np.ndarray, ang: np.ndarray, z: float, height: float | None) -> np.ndarray:
    """(n, 4, 4) placements: in-plane positions ``uv`` (n, 2), angles (n,), layer height z.

    The part's own x and y axes are its limb's plane axes turned by ``ang``, so a point at (x, y) on a part
    lands where the kinematic model puts it. A limb whose (e1, e2, normal) is left-handed (the figure's
    right side mirrors its left) then has its parts' z axis against the normal: a solid of ``height`` along
    its own z is placed from its top face, so it still fills z .. z + height along the normal. ``height``
    None keeps z along the normal and mirrors y instead (the mitre pair's solid is drawn that way).
    """
    o, e1, e2, nrm = (np.asarray(v, dtype=float) for v in (limb.origin_mm, limb.e1, limb.e2, limb.normal))
    n = ang.shape[0]
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    x = c * e1 + s * e2
    if height is None:
        zc = np.broadcast_to(nrm, (n, 3))
        y = np.cross(zc, x)
        lift = z
    else:
        y = -s * e1 + c * e2
        hand = float(np.sign(np.cross(e1, e2) @ nrm))
        zc = np.broadcast_to(hand * nrm, (n, 3))
        lift = z if hand > 0 else z + height
    origin = o + uv[:, :1] * e1 + uv[:, 1:2] * e2 + lift * nrm
    m = np.zeros((n, 4, 4))
    m[:, :3, 0], m[:, :3, 1], m[:, :3, 2], m[:, :3, 3] = x, y, zc, origin
    m[:, 3, 3] = 1.0
    return m


def axle_instances(mech: Mechanism, fab: Fabrication, poses: Poses, ids: set[str]) -> list[Instance]:
    """Just these limb axles' (after their lengths changed), collars' and spacers' instances, as
    :func:`part_instances` makes them."""
    return [i for i in part_instances(mech, fab, poses, only=ids) if i.id in ids]


def plate_instances(mech: Mechanism, fab: Fabrication, poses: Poses, ids: set[str]) -> list[Instance]:
    """Just these link plates' (and rockers') instances (after their holes changed: a bushing glued in), as
    :func:`part_instances` makes them."""
    return [i for i in part_instances(mech, fab, poses, only=ids) if i.id in ids] if ids else []


def part_instances(mech: Mechanism, fab: Fabrication, poses: Poses, only: set[str] | None = None) -> list[Instance]:
    """Every part as one solid in its own frame, with its placement at each crank angle of ``poses``.

    Args:
        only: Make just these limb axles, collars, spacers (:func:`axle_instances`) and link plates
            (:func:`plate_instances`).
    """
    cat = load_catalog(fab.catalog)
    T = float(mech.sheet.thickness_mm)
    kz = keys(mech)
    n = poses.crank.shape[0]
    out: list[Instance] = []
    full = mech  # the keyed parts an axle turns with, when making axles only
    if only is not None:
        mech = mech.replace(parts=tuple(p for p in mech.parts if p.id in only
                                        and isinstance(p, (Axle, Collar, Spacer, LinkPlate, RockerBar))))
        plates = {p.id for p in mech.parts if isinstance(p, (LinkPlate, RockerBar))}
        profiles: dict[str, Profile] = ({k: v for k, v in laser_profiles(full, fab, kz).items() if k in plates}
                                        if plates else {})
    else:
        profiles = laser_profiles(mech, fab, kz)
    cache: dict[Any, Any] = {}
    zero = np.zeros(n)

    def fixed_uv(uv: tuple[float, float]) -> np.ndarray:
        return np.broadcast_to(np.asarray(uv, dtype=float), (n, 2))

    for p in mech.parts:
        pid = p.id
        if p.limb is None or isinstance(p, BearingPlate):  # the frame's parts come below
            continue
        limb = mech.limb(p.limb)
        group = p.module or ("drive" if "/drive/" in pid else "links")
        z0 = float(p.z_mm[0]) if p.z_mm is not None else 0.0
        zr = (float(p.z_mm[0]), float(p.z_mm[1])) if p.z_mm is not None else None
        solid = None
        uv = ang = None
        if pid in profiles:
            prof = profiles[pid]
            if isinstance(p, SpurGear) and len(prof.holes) == 1:
                spec = GearSpec(p.teeth, p.module_mm, T, fab.pressure_angle_deg, fab.backlash_mm)
                ph = kz.phase.get(pid, 0.0)
                key = ("gear", spec, prof.holes[0], ph)
                if key not in cache:
                    cache[key] = gear_part(spec, prof.holes[0], fab.clearance_mm, ph)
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
            land = min(r - cat.get(q.catalog_id).outer_diameter_mm / 2 for q, r in ((a, ra), (b, rb)))
            idlers = tuple((float(q.position_mm[0]), float(q.position_mm[1]), cat.get(q.catalog_id).pitch_radius_mm)
                           for q in mech.parts_of(Idler, p.limb) if q.belt == pid)
            solid = _belt_solid(ca, ra, cb, rb, cat.get(p.catalog_id).width_mm, min(land, GT2_LAND_MM), idlers)
            # A belt's pulleys sit on axles fixed in one carrier: the loop moves with that carrier.
            carrier = p.carrier or "body"
            uv = poses.link_origin.get(carrier, np.zeros((n, 2)))
            ang = poses.link_angle.get(carrier, zero)
            z0 += 2.0
            zr = (z0, z0 + cat.get(p.catalog_id).width_mm)
        elif isinstance(p, Axle):
            zlo, zhi = (float(v) for v in p.z_mm)
            ref = kz.reference.get(pid)
            key = ("axle", p.diameter_mm, zhi - zlo, pid in kz.d_shafts)
            if key not in cache:
                cache[key] = axle_solid(float(p.diameter_mm), zhi - zlo, d_shaft=pid in kz.d_shafts)
            solid = cache[key]
            # A D-shaft turns with the parts keyed to it; a plain rod is drawn still (it is round).
            uv, z0 = poses.part_center[pid], zlo
            ang = frame_angle(poses, full.part(ref)) if ref is not None else zero
        elif isinstance(p, (Collar, Spacer)) and p.z_mm is not None and (
                p.axle in poses.part_center or p.axle == CRANK_SHAFT or isinstance(full.get_part(p.axle), Stud)):
            # Round about their axle: drawn still, at the axle's place, along the normal from z_mm[0]. (Its axle
            # read off the whole mechanism: with ``only`` it is seldom among the parts made; a mitre bracket's
            # collar on an 8 mm output axle was drawn with the 5 mm default's bore, 1.5 mm into the axle.)
            outer, bore = _ring_size(cat, p, _axle_diameter(full, p))
            key = ("ring", outer, bore, zr[1] - zr[0])
            if key not in cache:
                cache[key] = _ring_solid(outer, bore, zr[1] - zr[0])
            solid = cache[key]
            uv = (poses.part_center[p.axle] if p.axle in poses.part_center else fixed_uv(crank_trace(mech, limb))
                  if p.axle == CRANK_SHAFT else fixed_uv(full.part(p.axle).position_mm))
            ang = zero
        elif isinstance(p, Collar) and isinstance(full.get_part(p.axle), Pin) and p.z_mm is not None:
            # A retaining washer on a pin's end: it rides in the frame of the part the pin is set in.
            pin = full.part(p.axle)
            src = full.part(pin.joins[0])
            outer, bore = _ring_size(cat, p, float(pin.diameter_mm))
            x, y = (float(v) for v in pin.at_mm[0])
            key = ("pin_ring", outer, bore, zr[1] - zr[0], x, y)
            if key not in cache:
                cache[key] = bd.Pos(x, y, 0) * _ring_solid(outer, bore, zr[1] - zr[0])
            solid, uv, ang = cache[key], frame_origin(poses, src), frame_angle(poses, src)
        elif isinstance(p, Roller):
            # A ball bearing on its follower's pin: round, it rides in the follower's frame.
            fol = mech.part(p.on)
            x, y = (float(v) for v in p.at_mm)
            key = ("roller", p.outer_mm, p.bore_mm, zr[1] - zr[0], x, y)
            if key not in cache:
                cache[key] = bd.Pos(x, y, 0) * _ring_solid(float(p.outer_mm), float(p.bore_mm), zr[1] - zr[0])
            solid, uv, ang = cache[key], frame_origin(poses, fol), frame_angle(poses, fol)
        elif isinstance(p, Idler):
            key = ("idler", p.catalog_id)
            if key not in cache:
                cache[key] = _idler_solid(cat.get(p.catalog_id))
            solid, uv, ang = cache[key], fixed_uv(p.position_mm), zero
        elif isinstance(p, Stud):
            zlo, zhi = (float(v) for v in p.z_mm)
            key = ("stud", p.diameter_mm, zhi - zlo)
            if key not in cache:
                cache[key] = axle_solid(float(p.diameter_mm), zhi - zlo)
            solid, uv, ang = cache[key], fixed_uv(p.position_mm), zero
        elif isinstance(p, RodFitting) and isinstance(mech.get_part(p.rod), Stud):
            # Along the stud from its lower end (its at_mm are distances from there).
            stud = mech.part(p.rod)
            solid = _fitting_solid(p, float(stud.diameter_mm))
            uv, ang, z0 = fixed_uv(stud.position_mm), zero, float(stud.z_mm[0])
        elif isinstance(p, BevelPair):
            g = cat.get(p.catalog_id)
            solid = _bevel_solid(g, int(p.shaft_side if p.shaft_side is not None else -1),
                                 float(mech.part(p.axle).diameter_mm), float(mech.part(p.shaft).diameter_mm))
            uv, ang, z0 = poses.part_center[pid], zero, float(p.shaft_z_mm)
            zr = (z0 - g.outer_diameter_mm / 2, z0 + g.pitch_diameter_mm / 2 + g.hub_length_mm)
        if solid is None:
            continue
        # A pulley, an idler, a mitre pair and a stud's nuts are round about their axle: drawn along the normal
        # as they are.
        height = None if isinstance(p, (BevelPair, Pulley, Idler, RodFitting)) else (zr[1] - zr[0] if zr else T)
        axle = p.rod if isinstance(p, RodFitting) else p.axle
        out.append(Instance(pid, p.limb, group, p.kind, solid,
                            _frames(limb, np.asarray(uv), np.asarray(ang), z0, height),
                            zr, axle, ((0.0, 0.0, float(p.diameter_mm) / 2),) if isinstance(p, (Axle, Stud)) else ()))
    if only is not None:
        return out
    # Pins ride in the frame of the first part they join (a crank bar, a rocker).
    for pin in mech.parts_of(Pin):
        limb = mech.limb(pin.limb)
        src = mech.part(pin.joins[0])
        zlo, zhi = (float(v) for v in pin.z_mm)
        key = ("pin", pin.diameter_mm, zhi - zlo, tuple(map(tuple, pin.at_mm)))
        if key not in cache:
            rods = [bd.Pos(float(x), float(y), 0) * axle_solid(float(pin.diameter_mm), zhi - zlo)
                    for x, y in pin.at_mm]
            cache[key] = rods[0] if len(rods) == 1 else bd.Compound(children=rods)
        r = float(pin.diameter_mm) / 2
        out.append(Instance(pin.id, pin.limb, pin.module or "links", pin.kind, cache[key],
                            _frames(limb, frame_origin(poses, src), frame_angle(poses, src), zlo, zhi - zlo), (zlo, zhi), None,
                            tuple((float(x), float(y), r) for x, y in pin.at_mm)))
    out += _body_plate_instances(mech, fab, profiles, n) + _frame_instances(mech, fab, profiles, n)
    # The crank shaft along the body's left axis through every limb's stack, and its handle outside them all.
    crank = np.asarray(mech.crank.position_mm, dtype=float)
    ys = [float(lb.origin_mm[1]) + float(lb.normal[1]) * float(z)
          for lb in mech.limbs for p in mech.parts_of(Part, lb.name) if p.z_mm is not None for z in p.z_mm]
    # A mitre pair's shaft gear sits on the shaft beside its limb's joint: the shaft reaches past it.
    ys += [float(lb.origin_mm[1]) + s * cat.get(p.catalog_id).outer_diameter_mm
           for lb in mech.limbs for p in mech.parts_of(BevelPair, lb.name) for s in (-1.0, 1.0)]
    y0, y1 = min(ys) - 4.0, max(ys) + 4.0
    shaft_d = float(mech.part(CRANK_SHAFT).diameter_mm)
    shaft = axle_solid(shaft_d, y1 - y0, d_shaft=CRANK_SHAFT in kz.d_shafts)
    # The shaft and the handle keyed to it turn together about +y; at crank 0 their x is the body's +x.
    c = poses.crank * mech.crank.sense
    mh = np.zeros((n, 4, 4))
    mh[:, 0, 0], mh[:, 2, 0] = np.cos(c), -np.sin(c)
    mh[:, 0, 1], mh[:, 2, 1] = -np.sin(c), -np.cos(c)  # y = z x x: a proper rotation
    mh[:, 1, 2] = 1.0
    mh[:, 3, 3] = 1
    m = mh.copy()
    m[:, :3, 3] = (crank[0], y0, crank[2])
    out.append(Instance("crank/shaft", None, "crank", "axle", shaft, m, None, "crank/shaft", ((0.0, 0.0, shaft_d / 2),)))
    handle = profile_solid(profiles["crank/handle"], T, 0.0, fab.clearance_mm)
    mh[:, :3, 3] = (crank[0], y1 - T, crank[2])
    out.append(Instance("crank/handle", None, "crank", "crank_handle", handle, mh, None, "crank/shaft"))
    return out


def _rod_frame(rod: TieRod, n: int) -> np.ndarray:
    """A tie rod's placement: its own z along the rod from its start (it stays put as the crank turns)."""
    z = np.asarray(rod.axis, dtype=float)
    x = np.cross(z, UP)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, rod.start_mm
    return np.broadcast_to(m, (n, 4, 4)).copy()


def _fitting_solid(f: RodFitting, rod_d: float) -> bd.Part:
    """Nuts (hex) or washers (rings) along a rod's own z, each on its side of its ``at_mm``."""
    t = float(f.thickness_mm)
    if isinstance(f, Nut):
        piece = bd.extrude(bd.RegularPolygon(float(f.outer_mm) / 2, 6), t)
        bore = (rod_d + 0.1) / 2  # the thread as a slip fit: a nut on its rod is a fit, not an overlap
    else:
        piece = bd.Cylinder(float(f.outer_mm) / 2, t, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
        bore = (rod_d + 0.3) / 2  # ISO 7089: an M4 washer's hole is 4.3 mm
    piece = piece - bd.Cylinder(bore, 3 * t)
    pieces = [bd.Pos(0, 0, float(a) if sd > 0 else float(a) - t) * copy.deepcopy(piece)
              for a, sd in zip(f.at_mm, f.sides)]
    return pieces[0] if len(pieces) == 1 else bd.Compound(children=pieces)


def _frame_instances(mech: Mechanism, fab: Fabrication, profiles: dict[str, Profile], n: int) -> list[Instance]:
    """The frame's tie rods with their washers and nuts, and the stand's base plate."""
    out = []
    T = float(mech.sheet.thickness_mm)
    for rod in mech.parts_of(TieRod):
        m = _rod_frame(rod, n)
        r = float(rod.diameter_mm) / 2
        out.append(Instance(rod.id, None, "frame", rod.kind, axle_solid(2 * r, float(rod.length_mm)), m, None,
                            rod.id, ((0.0, 0.0, r),)))
    for f in mech.parts_of(RodFitting):
        rod = mech.part(f.rod)
        if not isinstance(rod, TieRod):
            continue  # an idler's stud's: with its limb's parts
        out.append(Instance(f.id, None, "frame", f.kind, _fitting_solid(f, float(rod.diameter_mm)), _rod_frame(rod, n),
                            None, rod.id))
    for b in mech.parts_of(BasePlate):
        x = np.asarray(b.x_dir, dtype=float)
        y = np.asarray(mech.crank.axis, dtype=float)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, np.cross(x, y), b.corner_mm
        out.append(Instance(b.id, None, "frame", b.kind, profile_solid(profiles[b.id], T, 0.0, fab.clearance_mm),
                            np.broadcast_to(m, (n, 4, 4)).copy(), None, None))
        for f in mech.parts_of(RubberFoot):
            if f.plate != b.id:
                continue
            from cadgen.frame import SEAT_GAP_MM

            # Stuck under the base (drawn a hair below it: a bond, not an overlap), in the base's frame.
            hgt, r = float(f.height_mm), float(f.diameter_mm) / 2
            pads = [bd.Pos(float(u), float(v), -hgt - SEAT_GAP_MM) *
                    bd.Cylinder(r, hgt, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN)) for u, v in f.at_mm]
            out.append(Instance(f.id, None, "frame", f.kind, pads[0] if len(pads) == 1 else bd.Compound(children=pads),
                                np.broadcast_to(m, (n, 4, 4)).copy(), None, None))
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
        # One leaf per physical piece: a bond's two pins are one part of the model and two leaves, _1 and _2.
        pieces = pl.solid.solids() if len(pl.solid.solids()) > 1 else [pl.solid]
        for k, solid in enumerate(pieces):
            solid.label = pl.id.replace("/", "_") + (f"_{k + 1}" if len(pieces) > 1 else "")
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
