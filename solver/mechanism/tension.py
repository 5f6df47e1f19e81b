"""Belt tension: a toothed idler inside each belt's loop, on a stud clamped in a slot of the body plate.

The layout picks belts whose pitch length is exactly the path round their two pulleys; a closed belt on
fixed centres cannot then be fitted over the flanges, nor tightened when it stretches or the holes are cut a
little off. Here each belt on the body gets the catalogue's next longer belt and an idler that pushes one span
outward until the path round the pulleys and the idler is that belt's pitch length. The idler turns on its
own bearings on a threaded stud, clamped in a slot of the limb's body plate by a washer and nut on the
plate's outer face and the stack below (washer, sleeve, washer, idler, washer, nut): slid outward along the
slot and clamped, it takes up the belt (from :data:`LOOSE_MM` of slack at one end to :data:`TAKE_UP_MM` past
the pitch length at the other).

Where the idler goes is decided on the kinematic model like the axles' stops (:mod:`solver.mechanism.build`):
along each span, at a few places, the idler, its stud, sleeve, washers and nuts must keep
the mechanism's clearance (``layout.clearance_mm``) from every part of the limb that reaches their heights,
over the whole slot and at every sampled crank angle; the slot keeps wood round the plate's other holes; the belt keeps
:data:`MIN_TEETH_IN_MESH` teeth on each pulley. A belt with no such place keeps its exact fit and no idler (the
build report lists it).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from parts_catalog import GT2_PITCH_MM, Catalog
from solver.kinematics import plane_crank_trace, simulate
from solver.layout import MIN_TEETH_IN_MESH
from solver.mechanism.model import (
    Axle,
    Belt,
    BevelPair,
    Collar,
    Idler,
    Mechanism,
    Nut,
    Part,
    Pulley,
    RodFitting,
    Spacer,
    Stud,
    Washer,
)

TENSION_SAMPLES = 72  # crank angles at which an idler's place is tested against the parts moving past it
LOOSE_MM = 3.0  # backed off to the slot's loose end, the belt has this much slack to slip it on
MIN_LOOSE_MM = 1.0  # or at least this much, where the loop is too narrow to back the idler off further
TAKE_UP_MM = 1.5  # pushed out to the tight end, the path is this much longer than the belt (tolerance, stretch)
MIN_EXTRA_MM = 2.0  # the belt is at least this much longer than the path round its two pulleys alone
BELT_CHOICES = 3  # the next longer belts tried when the shortest finds no room
FRACTIONS = (0.5, 0.35, 0.65, 0.2, 0.8)  # where along a span the idler is tried, from the middle out
FIT_GAP_MM = 0.05  # washers, sleeve and nuts drawn a hair apart along the stud: a clamp, not an overlap
WOOD_MM = 2.5  # between the slot and the plate's other holes
SLOT_CLEARANCE_MM = 0.3  # the slot is this much wider than the stud
PATH_SAMPLES = 720  # points on each circle of a belt's pitch path


def belt_path(circles: list[tuple[np.ndarray, float]], samples: int = PATH_SAMPLES) -> tuple[float, np.ndarray]:
    """A belt's pitch length round circles ``(centre, pitch radius)`` (their convex hull) and its wrap on each.

    The hull of points on the circles: arcs between two points of one circle count as arcs, so the length is
    exact but for the tangent points' placement (below 1e-4 mm for GT2 pulleys at 720 points).

    Returns:
        The length (mm) and each circle's wrap angle (radians; 0 for a circle inside the hull).
    """
    from scipy.spatial import ConvexHull

    ang = 2 * np.pi * np.arange(samples) / samples
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pts = np.concatenate([np.asarray(c, dtype=float) + r * ring for c, r in circles])
    owner = np.repeat(np.arange(len(circles)), samples)
    idx = np.arange(len(pts)) % samples
    v = ConvexHull(pts).vertices  # counter-clockwise in 2-D
    length, wraps = 0.0, np.zeros(len(circles))
    for i, j in zip(v, np.roll(v, -1)):
        if owner[i] == owner[j]:
            d = ((idx[j] - idx[i]) % samples) * 2 * np.pi / samples
            length += circles[owner[i]][1] * d
            wraps[owner[i]] += d
        else:
            length += float(np.linalg.norm(pts[j] - pts[i]))
    return float(length), wraps


def loop_path(circles: list[tuple[np.ndarray, float]]) -> tuple[float, np.ndarray]:
    """A belt's pitch length round circles ``(centre, pitch radius)`` taken counter-clockwise in this order
    (each on the loop's outside), and its wrap on each: exact, from the outer tangents.

    Raises:
        ValueError: The circles are not a convex loop in that order (a circle inside the others' hull).
    """
    k = len(circles)
    normals, length = [], 0.0
    for i in range(k):
        (ci, ri), (cj, rj) = circles[i], circles[(i + 1) % k]
        d = np.asarray(cj, dtype=float) - np.asarray(ci, dtype=float)
        D = float(np.hypot(*d))
        cos_b = (ri - rj) / D
        if abs(cos_b) >= 1.0:
            raise ValueError("one circle holds another")
        u = d / D
        sin_b = math.sqrt(1.0 - cos_b * cos_b)
        n = cos_b * u + sin_b * np.array([u[1], -u[0]])  # outward: right of the way round
        normals.append(math.atan2(n[1], n[0]))
        length += D * sin_b
    wraps = np.array([(normals[i] - normals[i - 1]) % (2 * np.pi) for i in range(k)])
    if abs(float(wraps.sum()) - 2 * np.pi) > 1e-6:
        raise ValueError("the circles are not a convex loop in this order")
    return length + sum(r * w for (_, r), w in zip(circles, wraps)), wraps


def tension_belts(mech: Mechanism, catalog: Catalog) -> Mechanism:
    """Add an idler, its stud and its fittings to every belt on the body that has room for one.

    A catalogue without idlers (or without the threaded rod, thin nuts, washers or tube they need) leaves the
    belts as they are.
    """
    if not catalog.idlers:
        return mech
    poses = simulate(mech, np.linspace(0.0, 2 * np.pi, TENSION_SAMPLES, endpoint=False))
    for belt in list(mech.parts_of(Belt)):
        if belt.carrier != "body" or belt.limb is None or belt.z_mm is None:
            continue
        for row in catalog.idlers:
            parts = _tensioner(mech, catalog, poses, belt, row)
            if parts is not None:
                new_belt, added = parts
                mech = mech.replace_part(new_belt)
                mech = mech.replace(parts=mech.parts + tuple(added))
                break
    return mech


def _hardware(catalog: Catalog, d: float) -> tuple | None:
    """The threaded rod, thin nut, washer and sleeve tube for a stud of diameter ``d`` (None: one is missing)."""
    from solver.mechanism.build import fastener, sleeve_tube

    rod = next((a for a in catalog.axles if a.profile == "threaded" and abs(a.diameter_mm - d) < 1e-9), None)
    nut, washer, tube = fastener(catalog, "thin_nut", d), fastener(catalog, "washer", d), sleeve_tube(catalog, d)
    if rod is None or nut is None or washer is None or tube is None:
        return None
    return rod, nut, washer, tube


def _centre(mech: Mechanism, poses, q: Pulley) -> np.ndarray:
    """A pulley's centre in its limb's plane (a crank pulley: the crank's trace)."""
    if q.id in poses.part_center:
        return np.asarray(poses.part_center[q.id][0], dtype=float)
    return plane_crank_trace(mech, q.limb)


def _tensioner(mech: Mechanism, catalog: Catalog, poses, belt: Belt, row) -> tuple[Belt, list[Part]] | None:
    """The belt made longer and its idler's parts, or None when there is no room for them."""
    hw = _hardware(catalog, row.bore_mm)
    if hw is None:
        return None
    rod, nut, washer, tube = hw
    qa, qb = (mech.part(q) for q in belt.pulleys)
    ca, cb = _centre(mech, poses, qa), _centre(mech, poses, qb)
    ra, rb = (catalog.get(q.catalog_id).pitch_radius_mm for q in (qa, qb))
    ri = row.pitch_radius_mm
    L0, _ = loop_path([(ca, ra), (cb, rb)])
    width = catalog.get(belt.catalog_id).width_mm
    band = (float(belt.z_mm[0]) + 2.0, float(belt.z_mm[0]) + 2.0 + width)  # where the CAD draws it
    mid = (band[0] + band[1]) / 2
    zi = (mid - row.width_mm / 2, mid + row.width_mm / 2)
    T = float(mech.sheet.thickness_mm)
    if zi[1] > -2 * (washer.length_mm + 2 * FIT_GAP_MM) - 0.5:
        return None  # no room for the sleeve between the plate and the idler
    tn, tw = nut.length_mm, washer.length_mm
    g = FIT_GAP_MM
    # Heights along the normal (the body plate is 0..T, the belts below it).
    top = T + g + tw + tn  # the stud's upper end, flush with its nut
    low = zi[0] - 2 * g - tw - tn  # and its lower end
    r_clamp = max(washer.head_diameter_mm, nut.head_diameter_mm) / 2
    # The stud's two ends keep the axial clearance from a part turning over (or under) them, as the check asks
    # (seen: a nut 0.25 mm under a fixed upper arm's gear D, which stands above the body plate).
    from solver.mechanism.build import AXIAL_CLEARANCE_MM as gap

    regions = [(zi, row.flange_diameter_mm / 2), ((zi[1], 0.0), r_clamp), ((low - gap, zi[0]), r_clamp),
               ((T, top + gap), r_clamp)]
    holes = _plate_holes(mech, catalog, belt.limb)
    teeth_a, teeth_b = (catalog.get(q.catalog_id).teeth for q in (qa, qb))
    belts = sorted((b.pitch_length_mm, b.id) for b in catalog.belts
                   if abs(b.width_mm - width) < 1e-9 and b.pitch_length_mm >= L0 + MIN_EXTRA_MM - 1e-9)
    d = cb - ca
    D = float(np.linalg.norm(d))
    u = d / D
    perp = np.array([-u[1], u[0]])
    cos_b = (ra - rb) / D
    sin_b = math.sqrt(max(0.0, 1.0 - cos_b * cos_b))
    for length, bid in belts[:BELT_CHOICES]:
        for side in (1.0, -1.0):
            m = cos_b * u + sin_b * side * perp  # the span's outward normal
            m_other = cos_b * u - sin_b * side * perp
            pa, pb = ca + ra * m, cb + rb * m
            for t in FRACTIONS:
                base = pa + t * (pb - pa)

                def at(delta: float, base: np.ndarray = base, m: np.ndarray = m) -> np.ndarray:
                    return base + (delta - ri) * m

                # Counter-clockwise, a span with its outward normal on the right runs from a to b.
                right = float(m @ np.array([u[1], -u[0]])) > 0

                def loop(delta: float, right: bool = right) -> tuple[float, np.ndarray]:
                    c = [(ca, ra), (at(delta), ri), (cb, rb)] if right else [(ca, ra), (cb, rb), (at(delta), ri)]
                    length, w = loop_path(c)
                    return length, (np.array([w[0], w[2]]) if right else w[:2])

                def path(delta: float) -> float:
                    return loop(delta)[0] if delta > 0 else L0

                nominal = _solve(path, length)
                tight = _solve(path, length + TAKE_UP_MM)
                if nominal is None or tight is None:
                    continue
                loose = _solve(path, length - LOOSE_MM) if length - LOOSE_MM > L0 + 1e-6 else 0.0
                # Inside the loop, the idler's teeth must clear the other span's teeth all along the slot: the
                # slot stops short of them, and must still give the belt some slack to slip it on.
                inner = -float((at(0.0) - (ca + ra * m_other)) @ m_other)
                grow = -float(m @ m_other)  # how fast the push opens that gap
                loose = max(loose, (ri + mech.layout.clearance_mm - inner) / max(grow, 1e-9))
                if loose >= nominal or path(loose) > length - MIN_LOOSE_MM:
                    continue
                _, wraps = loop(nominal)
                if min(wraps[0] * teeth_a, wraps[1] * teeth_b) / (2 * np.pi) < MIN_TEETH_IN_MESH:
                    continue
                ends = (at(loose), at(tight))
                if not _slot_clear(ends, row.bore_mm, holes):
                    continue
                pts = np.array([ends[0] + s * (ends[1] - ends[0]) for s in np.linspace(0.0, 1.0, 9)])
                if any(_touches(mech, catalog, poses, belt.limb, {belt.id}, pts, zr, r + mech.layout.clearance_mm)
                       for zr, r in regions):
                    continue
                return _parts(mech, belt, row, bid, length, path, (loose, nominal, tight), at, wraps,
                              (rod, nut, washer, tube), zi, (low, top))
    return None


def _solve(path, target: float) -> float | None:
    """The idler's push (mm past the span's line) at which the belt's path is ``target`` long."""
    from scipy.optimize import brentq

    hi = 80.0
    if path(hi) < target:
        return None
    if path(0.0) >= target:
        return 0.0
    return float(brentq(lambda x: path(x) - target, 0.0, hi, xtol=1e-6))


def _plate_holes(mech: Mechanism, catalog: Catalog, limb: str) -> list[tuple[np.ndarray, float]]:
    """The body plate's round holes (centre, diameter) in the limb's plane: its axles, the crank, its joint."""
    out = [(np.asarray(q.position_mm, dtype=float), float(q.diameter_mm)) for q in mech.parts_of(Axle, limb)
           if q.carrier == "body" and q.position_mm is not None]
    out.append((plane_crank_trace(mech, limb), float(mech.part("crank/shaft").diameter_mm)))
    out.append((np.zeros(2), 5.0))
    # Another tensioner's slot: points along it.
    for q in mech.parts_of(Stud, limb):
        a, b = (np.asarray(e, dtype=float) for e in q.slot_mm)
        out += [(a + s * (b - a), float(q.diameter_mm) + SLOT_CLEARANCE_MM) for s in np.linspace(0.0, 1.0, 9)]
    return out


def _slot_clear(ends: tuple[np.ndarray, np.ndarray], d: float, holes: list[tuple[np.ndarray, float]]) -> bool:
    """Whether a slot between ``ends`` for a stud of ``d`` keeps :data:`WOOD_MM` from the plate's other holes."""
    return all(_to_segment(c, *ends) >= (d + SLOT_CLEARANCE_MM) / 2 + (hd + 0.4) / 2 + WOOD_MM for c, hd in holes)


def _to_segment(c, a, b) -> float:  # noqa: ANN001
    """Distance from point ``c`` to the segment from ``a`` to ``b`` (a slot's centre line)."""
    c, a, b = (np.asarray(v, dtype=float) for v in (c, a, b))
    ab = b - a
    s = float(np.clip((c - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(c - (a + s * ab)))


def _touches(mech: Mechanism, catalog: Catalog, poses, limb: str, skip: set[str], pts: np.ndarray,
             zr: tuple[float, float], radius: float, shaft: bool = True) -> bool:
    """Whether a part of the limb reaching heights ``zr`` comes within ``radius`` of a point of ``pts`` at some
    sampled angle (the parts in ``skip`` aside: a belt whose loop an idler sits in; ``shaft`` False: the crank
    shaft too)."""
    from solver.mechanism.build import _blocked

    n = poses.crank.shape[0]
    trace = plane_crank_trace(mech, limb)
    # The crank shaft passes through every layer of the stack.
    if shaft and np.min(np.linalg.norm(pts - trace, axis=1)) < float(mech.part("crank/shaft").diameter_mm) / 2 + radius:
        return True
    return any(_blocked(mech, catalog, poses, limb, np.broadcast_to(c, (n, 2)), zr, radius, skip,
                        still=lambda p, c=c: _still_distance(mech, catalog, p, c)) is not None for c in pts)


def _still_distance(mech: Mechanism, catalog: Catalog, p: Part, c: np.ndarray) -> float | None:
    """Distance from ``c`` to a part that stands still on the body: another belt's tensioner (along its whole
    slot), a pulley or mitre pair on the crank's drive."""
    if isinstance(p, (Idler, Stud)) or (isinstance(p, (RodFitting, Spacer)) and isinstance(
            mech.get_part(p.rod if isinstance(p, RodFitting) else p.axle), Stud)):
        stud = p if isinstance(p, Stud) else mech.part(p.axle if isinstance(p, (Idler, Spacer)) else p.rod)
        r = (catalog.get(p.catalog_id).flange_diameter_mm / 2 if isinstance(p, Idler) else
             float(p.outer_mm) / 2 if isinstance(p, (RodFitting, Spacer)) else float(p.diameter_mm) / 2)
        return _to_segment(c, *stud.slot_mm) - r
    if isinstance(p, Pulley):
        return float(np.linalg.norm(c - plane_crank_trace(mech, p.limb))) - catalog.get(p.catalog_id).flange_diameter_mm / 2
    if isinstance(p, Collar) and p.axle == "crank/shaft":
        return float(np.linalg.norm(c - plane_crank_trace(mech, p.limb))) - catalog.get(p.catalog_id).outer_diameter_mm / 2
    if isinstance(p, BevelPair) and p.position_mm is not None:
        return float(np.linalg.norm(c - np.asarray(p.position_mm))) - catalog.get(p.catalog_id).outer_diameter_mm / 2
    return None


def _parts(mech: Mechanism, belt: Belt, row, bid: str, length: float, path, pushes: tuple[float, float, float],
           at, wraps: np.ndarray, hw: tuple, zi: tuple[float, float],
           span: tuple[float, float]) -> tuple[Belt, list[Part]]:
    """The longer belt and the tensioner's parts (idler, stud, sleeve, washers, nuts)."""
    rod, nut, washer, tube = hw
    loose, nominal, tight = pushes
    T = float(mech.sheet.thickness_mm)
    g, tw, tn = FIT_GAP_MM, washer.length_mm, nut.length_mm
    pos = tuple(_r(v) for v in at(nominal))
    slot = (tuple(_r(v) for v in at(loose)), tuple(_r(v) for v in at(tight)))
    base = f"{belt.id}_idler"
    sid = f"{base}/stud"
    common = {"limb": belt.limb, "module": belt.module, "carrier": "body"}
    low, top = span
    plate = f"{belt.limb}/body_plate"
    stud = Stud(id=sid, catalog_id=rod.id, axle=sid, position_mm=pos, z_mm=(_r(low), _r(top)),
                diameter_mm=float(row.bore_mm), plates=(plate,), slot_mm=slot, **common)
    wrap = min(wraps[0], wraps[1])
    idler = Idler(id=f"{base}/idler", catalog_id=row.id, axle=sid, position_mm=pos, z_mm=(_r(zi[0]), _r(zi[1])),
                  belt=belt.id, teeth=row.teeth, slot_mm=slot,
                  travel_mm=(_r(path(loose) - length), _r(path(tight) - length)), wrap_deg=_r(math.degrees(wrap)),
                  **common)
    # Along the stud from its lower end: nut and washer under the idler, washer over it, the sleeve, a washer
    # under the plate; a washer and nut on the plate's outer face.

    def rel(z: float) -> float:
        return _r(z - low)

    w_at = (rel(zi[0] - g - tw), rel(zi[1] + g), rel(-g - tw), rel(T + g))
    n_at = (rel(low), rel(T + g + tw))
    sleeve = (_r(zi[1] + 2 * g + tw), _r(-2 * g - tw))
    fittings: list[Part] = [
        Spacer(id=f"{base}/sleeve", catalog_id=tube.id, axle=sid, position_mm=pos, z_mm=sleeve,
               diameter_mm=float(row.bore_mm), outer_mm=float(tube.diameter_mm), **common),
        Washer(id=f"{sid}/washers", catalog_id=washer.id, rod=sid, at_mm=w_at, sides=(1, 1, 1, 1),
               thickness_mm=tw, outer_mm=washer.head_diameter_mm, quantity=4, z_mm=(_r(low), _r(top)), **common),
        Nut(id=f"{sid}/nuts", catalog_id=nut.id, rod=sid, at_mm=n_at, sides=(1, 1), thickness_mm=tn,
            outer_mm=nut.head_diameter_mm, quantity=2, z_mm=(_r(low), _r(top)), **common),
    ]
    new = replace(belt, catalog_id=bid, slack_teeth=_r((length - path(nominal)) / GT2_PITCH_MM))
    return new, [idler, stud] + fittings


def _r(x: float) -> float:
    return float(round(float(x), 9)) + 0.0


BELT_FIT_MM = 0.5  # a belt's path round its pulleys (and idler) may differ this much from its pitch length


def belt_fits(mech: Mechanism, catalog: Catalog) -> tuple[list[dict[str, str]], list[str]]:
    """Belts that do not fit as placed, and belts with no tensioner.

    A belt fits when the path round its pulleys and its idler (the convex hull of their pitch circles, with the
    idler where it is designed to sit) is its pitch length within :data:`BELT_FIT_MM`, and its idler lies on its
    stud's slot; a belt too long for its path hangs slack, one too short cannot be fitted.

    Returns:
        ``{"belt", "why"}`` for each belt that does not fit, and the ids of belts on the body with no idler.
    """
    poses = simulate(mech, np.zeros(1))
    bad, untensioned = [], []
    for belt in mech.parts_of(Belt):
        qa, qb = (mech.part(q) for q in belt.pulleys)
        circles = [(_centre(mech, poses, q), catalog.get(q.catalog_id).pitch_radius_mm) for q in (qa, qb)]
        idlers = [q for q in mech.parts_of(Idler, belt.limb) if q.belt == belt.id]
        for q in idlers:
            circles.append((np.asarray(q.position_mm, dtype=float), catalog.get(q.catalog_id).pitch_radius_mm))
            stud = mech.get_part(q.axle)
            if isinstance(stud, Stud):
                c = np.asarray(q.position_mm, dtype=float)
                if _to_segment(c, *stud.slot_mm) > 1e-3 or np.linalg.norm(c - np.asarray(stud.position_mm)) > 1e-3:
                    bad.append({"belt": belt.id, "why": f"its idler {q.id} is not on its stud's slot"})
        if not idlers and belt.carrier == "body":
            untensioned.append(belt.id)
        length, _ = belt_path(circles)
        pitch = catalog.get(belt.catalog_id).pitch_length_mm
        if abs(length - pitch) > BELT_FIT_MM:
            what = "hangs slack" if pitch > length else "is too short to fit"
            bad.append({"belt": belt.id, "why": f"its path round {len(circles)} wheels is {length:.1f} mm; the belt "
                                                f"({belt.catalog_id}, {pitch:g} mm) {what}"})
    return bad, untensioned


def tension_summary(mech: Mechanism) -> dict:
    """The belts and their tensioners, for the build's figures: each belt with its idler's slot (length, slack
    at the loose end, take-up at the tight end), and the belts on the body with none."""
    rows = []
    idlers = {q.belt: q for q in mech.parts_of(Idler)}
    for b in mech.parts_of(Belt):
        q = idlers.get(b.id)
        if q is None:
            rows.append({"belt": b.id, "catalog_id": b.catalog_id, "idler": None})
            continue
        (x0, y0), (x1, y1) = q.slot_mm
        rows.append({"belt": b.id, "catalog_id": b.catalog_id, "idler": q.id, "slot_mm": math.hypot(x1 - x0, y1 - y0),
                     "slack_mm": -float(q.travel_mm[0]), "take_up_mm": float(q.travel_mm[1]),
                     "wrap_deg": float(q.wrap_deg)})
    return {"belts": rows, "tensioned": sum(r["idler"] is not None for r in rows),
            "untensioned": [r["belt"] for r in rows if r["idler"] is None]}


def hold_crank_shaft(mech: Mechanism, catalog: Catalog) -> Mechanism:
    """Two shaft collars holding the crank shaft along its axis: one on each face of a body plate it turns in
    (the first sagittal limb's, from the midline out, where both have room at 72 crank angles). A catalogue
    without a collar of the shaft's bore leaves the shaft unheld (the check says so)."""
    shaft = mech.part("crank/shaft")
    rows = sorted((c.width_mm, c.id, c) for c in catalog.collars if abs(c.bore_mm - float(shaft.diameter_mm)) < 1e-9)
    if not rows:
        return mech
    collar = rows[0][2]
    T = float(mech.sheet.thickness_mm)
    poses = simulate(mech, np.linspace(0.0, 2 * np.pi, TENSION_SAMPLES, endpoint=False))
    limbs = sorted((lb for lb in mech.limbs if lb.plane == "sagittal" and not lb.bevel),
                   key=lambda lb: abs(float(lb.origin_mm[1])))
    for lb in limbs:
        trace = plane_crank_trace(mech, lb.name)
        faces = ((T, T + collar.width_mm), (-collar.width_mm, 0.0))
        r = collar.outer_diameter_mm / 2 + mech.layout.clearance_mm
        if any(_touches(mech, catalog, poses, lb.name, set(), trace[None, :], zr, r, shaft=False) for zr in faces):
            continue
        added = tuple(Collar(id=f"{lb.name}/drive/shaft_collar_{k + 1}", limb=lb.name, module=None, carrier="body",
                             catalog_id=collar.id, axle="crank/shaft", position_mm=(_r(trace[0]), _r(trace[1])),
                             z_mm=(_r(z[0]), _r(z[1])), quantity=1) for k, z in enumerate(faces))
        return mech.replace(parts=mech.parts + added)
    return mech
