"""2D profiles of laser-cut parts: closed contours of lines and arcs (bulges).

One representation serves both outputs: the DXF (closed LWPOLYLINE, arcs as
bulges, mm) and the 3D solid (the profile extruded by the sheet thickness).
Kerf compensation is exact for the primitives (a bar's outline grows by half
the kerf, its holes shrink by half) and by vertex offset for polygons such as
gear outlines, whose vertices are dense.

A contour is a list of ``(x, y, bulge)``: the bulge of a vertex describes the
segment to the next vertex (0: straight; ``tan(angle / 4)``, positive counter-
clockwise: an arc). Outer contours run counter-clockwise, holes clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solver.geometry import circles_hull, convex_hull

Contour = list[tuple[float, float, float]]

# A D-shaft's flat and a keyed hole's flat are this fraction of their radius from the centre.
D_FLAT = 0.8


def circle(cx: float, cy: float, r: float, ccw: bool = True) -> Contour:
    """A circle as two half-circle bulges."""
    b = 1.0 if ccw else -1.0
    return [(cx + r, cy, b), (cx - r, cy, b)]


def d_hole(cx: float, cy: float, r: float, flat: float, angle: float = 0.0) -> Contour:
    """A D-shaped hole (round with one flat at distance ``flat`` from the centre), clockwise.

    Keys a part to an axle with a filed flat: the part turns with the axle.
    """
    half = math.acos(min(max(flat / r, -1.0), 1.0))
    a0, a1 = angle + half, angle - half + 2 * math.pi  # the arc runs from a0 round to a1 (CCW)
    sweep = a1 - a0
    p0 = (cx + r * math.cos(a0), cy + r * math.sin(a0))
    p1 = (cx + r * math.cos(a1), cy + r * math.sin(a1))
    # Clockwise: from p0 down the flat to p1, then clockwise round the far side back to p0.
    return [(p0[0], p0[1], 0.0), (p1[0], p1[1], -math.tan(sweep / 4))]


def long_hole(x0: float, y0: float, x1: float, y1: float, r: float) -> Contour:
    """A slot with round ends of radius ``r`` round the segment from (x0, y0) to (x1, y1), clockwise (a hole)."""
    L = math.hypot(x1 - x0, y1 - y0)
    if L < 1e-9:
        return circle(x0, y0, r, ccw=False)
    ux, uy = (x1 - x0) / L, (y1 - y0) / L
    nx, ny = -uy * r, ux * r  # r to the left of the way from 0 to 1
    # Clockwise: along the left side from 0 to 1, round the far end, back along the right, round the near end.
    return [(x0 + nx, y0 + ny, 0.0), (x1 + nx, y1 + ny, -1.0), (x1 - nx, y1 - ny, 0.0), (x0 - nx, y0 - ny, -1.0)]


def contour_area(c: Contour) -> float:
    """Signed area (counter-clockwise positive), arcs included."""
    area = 0.0
    n = len(c)
    for i in range(n):
        x0, y0, b = c[i]
        x1, y1, _ = c[(i + 1) % n]
        area += 0.5 * (x0 * y1 - x1 * y0)
        if b:
            theta = 4 * math.atan(b)
            chord = math.hypot(x1 - x0, y1 - y0)
            if chord > 0:
                r = chord / (2 * math.sin(abs(theta) / 2))
                seg = 0.5 * r * r * (abs(theta) - math.sin(abs(theta)))
                area += math.copysign(seg, theta)
    return area


def contour_points(c: Contour, seg_deg: float = 10.0) -> np.ndarray:
    """The contour as points, arcs sampled every ``seg_deg`` degrees."""
    out = []
    n = len(c)
    for i in range(n):
        x0, y0, b = c[i]
        x1, y1, _ = c[(i + 1) % n]
        out.append((x0, y0))
        if b:
            theta = 4 * math.atan(b)
            chord = math.hypot(x1 - x0, y1 - y0)
            if chord == 0:
                continue
            r = chord / (2 * math.sin(abs(theta) / 2))
            mx, my = (x0 + x1) / 2, (y0 + y1) / 2
            # Signed distance of the centre along the chord's left normal: left of a counter-clockwise
            # minor arc, right of a major one; mirrored for clockwise arcs.
            d = math.copysign(1.0, theta) * r * math.cos(abs(theta) / 2)
            nx, ny = -(y1 - y0) / chord, (x1 - x0) / chord
            cx, cy = mx + d * nx, my + d * ny
            a0 = math.atan2(y0 - cy, x0 - cx)
            k = max(2, int(abs(math.degrees(theta)) / seg_deg))
            for j in range(1, k):
                a = a0 + theta * j / k
                out.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return np.array(out)


def point_in_polygon(poly: np.ndarray, x: float, y: float) -> bool:
    """Even-odd point in polygon (``poly``: (n, 2+) vertices, closed implicitly)."""
    xs, ys = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    cross = (ys > y) != (yn > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = xs + (y - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(cross & (x < xi)) % 2)


def offset_polygon(points: np.ndarray, d: float) -> np.ndarray:
    """Offset a counter-clockwise polygon outward by ``d`` (negative: inward), vertex normals."""
    p = np.asarray(points, dtype=float)
    prev = np.roll(p, 1, axis=0)
    nxt = np.roll(p, -1, axis=0)
    t1 = p - prev
    t2 = nxt - p
    n1 = np.stack([t1[:, 1], -t1[:, 0]], axis=1)
    n2 = np.stack([t2[:, 1], -t2[:, 0]], axis=1)
    n1 /= np.maximum(np.linalg.norm(n1, axis=1, keepdims=True), 1e-12)
    n2 /= np.maximum(np.linalg.norm(n2, axis=1, keepdims=True), 1e-12)
    nrm = n1 + n2
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    cos_half = np.clip(np.sum(nrm * n1, axis=1), 0.3, 1.0)
    return p + nrm * (d / cos_half)[:, None]


@dataclass(frozen=True)
class Hole:
    """A hole: round (free) or D-shaped (keyed), at (x, y), for an axle or pin of diameter ``d``.

    A keyed hole's flat faces ``angle`` (radians, in the part's frame), where the axle's flat is when the
    part is on it.
    """

    x: float
    y: float
    d: float
    keyed: bool = False
    angle: float = 0.0


@dataclass(frozen=True)
class Profile:
    """A laser-cut part's outline and holes, in mm, in the part's own frame.

    Attributes:
        name: Part id (also the DXF file name and the label).
        outer: Outer contour without kerf, counter-clockwise.
        holes: The holes.
        kind: ``bar``, ``plate``, ``gear`` ...
        polygon: True when ``outer`` is a dense polygon (offset by vertex normals).
        label: Text engraved on the part.
        slots: Rectangular holes ``(x0, y0, x1, y1)`` as they must come out (a tab's slot, its clearance in).
        marks: Engraved timing marks, each a closed outline (a thin line, or an arrow) in the part's frame.
        long_holes: Slots with round ends ``(x0, y0, x1, y1, d)``: a stud of diameter ``d`` slides from one
            centre to the other (cut like a free hole: ``d`` plus the clearance).
        cutouts: Dense polygonal holes as they must come out (a cam ring's track), counter-clockwise points:
            cut with the kerf inside them, no clearance added.
    """

    name: str
    outer: Contour
    holes: tuple[Hole, ...] = ()
    kind: str = "plate"
    polygon: bool = False
    label: str = ""
    slots: tuple[tuple[float, float, float, float], ...] = ()
    marks: tuple[tuple[tuple[float, float], ...], ...] = ()
    long_holes: tuple[tuple[float, float, float, float, float], ...] = ()
    cutouts: tuple[tuple[tuple[float, float], ...], ...] = ()

    def contours(self, kerf: float = 0.0, clearance: float = 0.0) -> list[Contour]:
        """Cut contours with kerf compensation: the outer one out, holes in, by half the kerf.

        Args:
            kerf: Width the beam removes, mm.
            clearance: Added to every free hole's diameter (keyed holes get half of it).
        """
        half = kerf / 2
        out = []
        if half == 0:
            out.append(list(self.outer))
        elif self.polygon:
            pts = offset_polygon(np.array([(x, y) for x, y, _ in self.outer]), half)
            out.append([(float(x), float(y), 0.0) for x, y in pts])
        else:
            out.append(_offset_primitive(self.outer, half))
        for h in self.holes:
            d = h.d + (clearance / 2 if h.keyed else clearance) - kerf
            r = d / 2
            if h.keyed:
                out.append(d_hole(h.x, h.y, r, D_FLAT * r, h.angle))
            else:
                out.append(circle(h.x, h.y, r, ccw=False))
        for x0, y0, x1, y1 in self.slots:
            # The beam's half kerf outside the line makes the slot: the line runs that much inside it.
            x0, y0, x1, y1 = x0 + half, y0 + half, x1 - half, y1 - half
            out.append([(x0, y0, 0.0), (x0, y1, 0.0), (x1, y1, 0.0), (x1, y0, 0.0)])
        for x0, y0, x1, y1, d in self.long_holes:
            out.append(long_hole(x0, y0, x1, y1, (d + clearance - kerf) / 2))
        for poly in self.cutouts:
            pts = np.asarray(poly, dtype=float)
            if half:
                pts = offset_polygon(pts, -half)
            out.append([(float(x), float(y), 0.0) for x, y in pts[::-1]])  # clockwise, as a hole
        return out

    def area(self, kerf: float = 0.0, clearance: float = 0.0) -> float:
        """Net area of the cut part (outer minus holes), mm^2."""
        cs = self.contours(kerf, clearance)
        return abs(contour_area(cs[0])) - sum(abs(contour_area(c)) for c in cs[1:])


def _offset_primitive(c: Contour, d: float) -> Contour:
    """Offset a contour of lines and arcs made by :func:`stadium` / :func:`rounded_polygon`."""
    pts = np.array([(x, y) for x, y, _ in c])
    # Every vertex of our primitives sits where a line meets an arc tangentially: move it along the
    # outward normal of its adjacent straight segment.
    out: Contour = []
    n = len(c)
    for i in range(n):
        x, y, b = c[i]
        if b == 0:  # line from i to i+1: normal of that line
            x1, y1 = pts[(i + 1) % n]
            tx, ty = x1 - x, y1 - y
        else:  # arc from i: the incoming line (i-1 -> i)
            x0, y0 = pts[i - 1]
            tx, ty = x - x0, y - y0
        L = math.hypot(tx, ty) or 1.0
        out.append((x + d * ty / L, y - d * tx / L, b))
    return out


def stadium(length: float, width: float) -> Contour:
    """A bar from (0, 0) to (length, 0) with round ends, counter-clockwise."""
    r = width / 2
    return [(0.0, -r, 0.0), (length, -r, 1.0), (length, r, 0.0), (0.0, r, 1.0)]


def bar(name: str, length: float, width: float, holes: list[Hole], kind: str = "bar", label: str = "") -> Profile:
    """A bar with holes along it."""
    return Profile(name, stadium(length, width), tuple(holes), kind, False, label or name)


def hull_plate(name: str, centers: list[tuple[float, float]], margin: float, holes: list[Hole], label: str = "") -> Profile:
    """A plate: the convex hull of circles of radius ``margin`` round the given centres."""
    pts = []
    for cx, cy in centers:
        for a in np.linspace(0, 2 * np.pi, 24, endpoint=False):
            pts.append((cx + margin * math.cos(a), cy + margin * math.sin(a)))
    hull = convex_hull(np.array(pts))
    return Profile(name, [(float(x), float(y), 0.0) for x, y in hull], tuple(holes), "plate", True, label or name)


def hull_of_circles(name: str, circles: list[tuple[float, float, float]], holes: list[Hole], kind: str = "plate",
                    label: str = "") -> Profile:
    """A part shaped as the convex hull of circles ``(x, y, r)`` (a lever with a boss, a plate round holes).

    The hull is a polygon on the circles (:data:`~solver.geometry.HULL_SIDES` sides each), drawn round them (circumscribed), so no point of a
    circle is outside the part.
    """
    hull = circles_hull(circles)
    return Profile(name, [(float(x), float(y), 0.0) for x, y in hull], tuple(holes), kind, True, label or name)


def union_of_hulls(name: str, groups: list[list[tuple[float, float, float]]], holes: list[Hole], kind: str = "plate",
                   label: str = "") -> Profile:
    """A part shaped as the union of convex hulls of circles, each group ``[(x, y, r), ...]`` one hull (a bar
    with a lobe reaching to a boss beside it: not the hull of all, which may sweep over a part nearby).

    Each hull is drawn as :func:`hull_of_circles` draws it; the union is manifold3d's (one outline: the groups
    must overlap).

    Raises:
        ValueError: The hulls fall apart into more than one piece.
    """
    import manifold3d

    pieces = [np.array([(x, y) for x, y, _ in hull_of_circles(name, g, []).outer]) for g in groups if g]
    cs = manifold3d.CrossSection.batch_boolean([manifold3d.CrossSection([q]) for q in pieces],
                                               manifold3d.OpType.Add)
    polys = [np.asarray(q, dtype=float) for q in cs.to_polygons()]
    if len(polys) != 1:
        raise ValueError(f"{name}: the outline's {len(pieces)} hulls make {len(polys)} pieces, not one")
    out = polys[0]
    if contour_area([(float(x), float(y), 0.0) for x, y in out]) < 0:
        out = out[::-1]
    return Profile(name, [(float(x), float(y), 0.0) for x, y in out], tuple(holes), kind, True, label or name)


MARK_WIDTH_MM = 0.4  # an engraved timing mark's line width


def timing_mark(angle: float, r0: float, r1: float, arrow: bool = False) -> tuple[tuple[float, float], ...]:
    """A radial engraved mark from radius ``r0`` to ``r1`` at ``angle`` (radians), as a closed outline.

    A plain mark is a thin line (two meshing gears' marks face each other); an arrow has a head at ``r1``
    (it points where the guide says, e.g. up).
    """
    c, s = math.cos(angle), math.sin(angle)
    w = MARK_WIDTH_MM / 2
    if arrow:
        head = min(2.0, (r1 - r0) / 2)
        loc = [(r0, -w), (r1 - head, -w), (r1 - head, -1.0), (r1, 0.0), (r1 - head, 1.0), (r1 - head, w), (r0, w)]
    else:
        loc = [(r0, -w), (r1, -w), (r1, w), (r0, w)]
    return tuple((float(c * x - s * y), float(s * x + c * y)) for x, y in loc)
