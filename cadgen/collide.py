"""Assembly check over a crank turn (manifold3d): overlaps, fits and support.

Every part becomes one manifold3d ``Manifold`` in its own frame (OCC
tessellation, vertices merged so the mesh is closed); at each sampled crank
angle it is moved by its pose from the kinematic model. Then:

1. **No two solids overlap**, intended contacts included: every pair is
   measured. Gears mesh at their tooth phase with backlash, axles turn in
   free holes with clearance, D-shafts sit in keyed holes with their flats,
   belts ride on the pulleys' outer diameter, pins pass through their holes.
2. **Every fit is real** (:func:`fits`): each joint of the model that is a
   shaft in a part (an axle in the gears, bars and plates on it and in the
   plate that carries it, the crank shaft in the body plates and the
   handle, a pin in the two parts it joins) is verified on the solids: a
   ring of the holder's material round the shaft must be there, so a plate
   cut mirrored, a missing hole's boss or a pin beside its part fail.
3. Pairs in relative motion that are not fits keep the mechanism's
   clearance apart (``layout.clearance_mm``, the one setting the layout, the
   retention, the tensioners and the frame keep; :data:`CLEARANCE_SLACK_MM`
   less is allowed for the tessellation): closer pairs fail the check.

A broad phase on axis-aligned boxes (and, within a limb, on layers along the
plane normal) skips pairs that cannot meet. Pairs that keep one pose to each
other are measured once, as are pairs turning about the axis of a member that
is round about it (a plain rod past a belt); a fit turning about one member's
axis (a shaft in its round hole) at a few angles. A pair that is no fit gets
its gap measured first and the boolean only where the gap is 0.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cadgen.cad import Fabrication, Instance, part_instances
from parts_catalog import load_catalog
from solver.geometry import segments_distance
from solver.kinematics import simulate
from solver.mechanism import (
    Axle,
    BasePlate,
    BearingPlate,
    Belt,
    BeltDrive,
    BevelPair,
    Cam,
    CamPlate,
    Collar,
    CouplerBar,
    Fixed,
    FourBar,
    Idler,
    LaserPart,
    Mechanism,
    Mesh,
    Mount,
    Nut,
    Pin,
    Rigid,
    RodFitting,
    RubberFoot,
    Spacer,
    Stud,
    TieRod,
    holds_place,
    keyed,
    turns_with_axle,
)
from solver.mechanism.build import AXIAL_CLEARANCE_MM
from solver.mechanism.tension import belt_fits

VOLUME_EPS_MM3 = 1e-3
# Tessellation: a chord of a 2.5 mm hole or rod then sags 0.0125 mm, a quarter of the tightest fit modelled
# (a stock bore 0.025 mm over its rod, each side), so fits do not show as overlaps of the meshes.
MESH_LINEAR_MM = 0.02
MESH_ANGULAR_RAD = 0.2


@dataclass(frozen=True)
class Collision:
    """Two parts that intersect at some crank angles (``fit``: the intended contact that failed, if one)."""

    a: str
    b: str
    angles_deg: tuple[float, ...]
    max_depth_mm: float
    max_volume_mm3: float
    fit: str | None = None


@dataclass(frozen=True)
class CollisionReport:
    """Result of :func:`check_collisions`."""

    samples: int
    parts: int
    pairs_checked: int
    pairs_after_broad_phase: int
    collisions: tuple[Collision, ...]
    too_close: tuple[dict[str, Any], ...]  # pairs in relative motion closer than the clearance: a, b, gap, angles
    min_clearance_mm: float
    clearance_by_angle: tuple[float, ...] = field(repr=False)
    time_s: float = 0.0
    closest: dict[str, Any] | None = None  # the pair with the smallest clearance: a, b, angle_deg, clearance_mm
    fits: tuple[dict[str, Any], ...] = ()  # every intended contact: a, b, kind, overlap and (rings) support
    unsupported: tuple[dict[str, Any], ...] = ()  # fits whose holder has no material round the shaft
    unrealised: tuple[dict[str, Any], ...] = ()  # joints of the model with no feature (a pin, a key, a belt)
    unheld: tuple[dict[str, Any], ...] = ()  # module axles whose stack nothing holds together (see unheld_axles)
    belts: tuple[dict[str, Any], ...] = ()  # belts whose path is not their length (solver.mechanism.tension.belt_fits)
    untensioned: tuple[str, ...] = ()  # belts with no idler to take them up (reported, not a failure)
    clearance_mm: float = 1.0  # the clearance asked of pairs in relative motion
    measured_to_mm: float = math.inf  # gaps are measured up to this; a larger one reads as this
    axial_clearance_mm: float = 0.5  # asked of two layers of a limb whose parts sweep across each other
    closest_axial: dict[str, Any] | None = None  # such a pair closer than the clearance: a, b, angle, gap
    loose: tuple[str, ...] = ()  # parts no chain of contacts holds to the stand (see loose_parts)
    tilting: tuple[dict[str, Any], ...] = ()  # axles in one short bearing (see unsupported_axles)
    wobbly: tuple[str, ...] = ()  # still plates the stand holds on one axis only (see wobbly_parts)
    cams: tuple[dict[str, Any], ...] = ()  # cam rollers not running in their track (see cam_contacts)

    @property
    def ok(self) -> bool:
        """True when nothing overlaps (intended contacts included), parts in relative motion keep their
        clearance, every fit is there, every joint real, every axle's stack held, every belt the length of
        its path and every part held to the stand, every still plate fixed to it (not hung on one shaft)."""
        return (not self.collisions and not self.too_close and not self.unsupported and not self.unrealised
                and not self.unheld and not self.belts and not self.loose and not self.tilting and not self.wobbly
                and not self.cams)

    @property
    def clearance_text(self) -> str:
        """The smallest clearance as a reader should take it: ``1.45 mm``, or ``2.00 mm or more`` where no
        pair came within the distance gaps are measured to."""
        return clearance_text(self.min_clearance_mm, self.measured_to_mm)

    @property
    def state(self) -> str:
        """``clear``, or what failed: ``2 overlapping pairs, 1 fits without their holder``."""
        if self.ok:
            return "clear"
        return ", ".join(f"{n} {what}" for n, what in ((len(self.collisions), "overlapping pairs"),
                                                        (len(self.too_close), f"pairs closer than "
                                                                              f"{self.clearance_mm:g} mm"),
                                                        (len(self.unsupported), "fits without their holder"),
                                                        (len(self.unrealised), "joints with no feature"),
                                                        (len(self.unheld), "axles not held"),
                                                        (len(self.belts), "belts that do not fit"),
                                                        (len(self.loose), "parts not held to the stand"),
                                                        (len(self.tilting), "axles in one short bearing"),
                                                        (len(self.wobbly), "plates hung on one axis"),
                                                        (len(self.cams), "cam rollers off their track")) if n)

    def to_dict(self) -> dict[str, Any]:
        """The collision.json document."""
        return {
            "samples": self.samples, "parts": self.parts, "pairs_checked": self.pairs_checked,
            "pairs_after_broad_phase": self.pairs_after_broad_phase,
            "collisions": [{"a": c.a, "b": c.b, "angles_deg": list(c.angles_deg), "max_depth_mm": c.max_depth_mm,
                            "max_volume_mm3": c.max_volume_mm3, "fit": c.fit} for c in self.collisions],
            "too_close": list(self.too_close), "clearance_mm": self.clearance_mm,
            "min_clearance_mm": self.min_clearance_mm, "measured_to_mm": self.measured_to_mm,
            "axial_clearance_mm": self.axial_clearance_mm, "closest_axial": self.closest_axial,
            "time_s": self.time_s, "ok": self.ok, "closest": self.closest,
            "fits": list(self.fits), "unsupported": list(self.unsupported), "unrealised": list(self.unrealised),
            "unheld": list(self.unheld), "belts": list(self.belts), "untensioned": list(self.untensioned),
            "loose": list(self.loose), "tilting": list(self.tilting), "wobbly": list(self.wobbly),
            "cams": list(self.cams),
        }


def clearance_text(gap: float, measured_to: float) -> str:
    """``1.45 mm``, or ``2.00 mm or more`` when ``gap`` is the distance gaps were measured to."""
    return f"{gap:.2f} mm" + (" or more" if gap >= measured_to - 1e-9 else "")


_STL_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def _manifold(solid: Any, folder: str | None = None):  # noqa: ANN202
    """A solid's closed triangle mesh as a ``manifold3d.Manifold``.

    OCC meshes the solid (MESH_LINEAR_MM chordal error, MESH_ANGULAR_RAD angular) and
    writes binary STL, read back with numpy: three times faster than walking the triangulation from
    Python. Shared corners are made one vertex, then ``merge`` joins the seams between faces.

    Args:
        solid: A build123d shape.
        folder: A scratch folder for the STL file (None: a temporary one just for this call).
    """
    extruded = _extruded(solid)
    if extruded is not None:
        return extruded
    if folder is None:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            return _manifold(solid, d)
    import manifold3d
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.StlAPI import StlAPI_Writer

    BRepMesh_IncrementalMesh(solid.wrapped, MESH_LINEAR_MM, False, MESH_ANGULAR_RAD, True)
    writer = StlAPI_Writer()
    writer.ASCIIMode = False
    path = os.path.join(folder, "part.stl")
    if not writer.Write(solid.wrapped, path):
        raise ValueError("OCC could not mesh the solid")
    buf = Path(path).read_bytes()
    n = int(np.frombuffer(buf, "<u4", 1, 80)[0])
    tri = np.frombuffer(buf, _STL_RECORD, n, 84)["v"].reshape(-1, 3)
    verts, index = np.unique(tri, axis=0, return_inverse=True)
    mesh = manifold3d.Mesh(vert_properties=verts.astype(np.float32),
                           tri_verts=index.reshape(-1, 3).astype(np.uint32))
    mesh.merge()
    m = manifold3d.Manifold(mesh)
    if m.status() != manifold3d.Error.NoError:
        raise ValueError(f"not a closed mesh ({m.status()})")
    return m


def _cap_outline(face: Any) -> list[list[tuple[float, float]]]:
    """A planar face's wires as (x, y) rings, each edge divided as OCC's mesher divides it."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepTools import BRepTools_WireExplorer
    from OCP.GCPnts import GCPnts_TangentialDeflection
    from OCP.TopAbs import TopAbs_REVERSED, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    wires = TopExp_Explorer(face.wrapped, TopAbs_WIRE)
    while wires.More():
        ring: list[tuple[float, float]] = []
        edges = BRepTools_WireExplorer(TopoDS.Wire_s(wires.Current()), TopoDS.Face_s(face.wrapped))
        while edges.More():
            division = GCPnts_TangentialDeflection(BRepAdaptor_Curve(edges.Current()), MESH_ANGULAR_RAD,
                                                   MESH_LINEAR_MM, 2)
            pts = [division.Value(k) for k in range(1, division.NbPoints() + 1)]
            if edges.Orientation() == TopAbs_REVERSED:
                pts.reverse()
            ring += [(p.X(), p.Y()) for p in pts[:-1]]  # the next edge starts where this one ends
            edges.Next()
        if len(ring) >= 3:
            out.append(ring)
        wires.Next()
    return out


def _extruded(solid: Any):  # noqa: ANN202
    """A solid that is a prism along its z axis, meshed from its bottom face's outline; else None.

    A prism here: every face is a plane across z at one of two heights (the caps), or runs along z (a plane,
    cylinder or extrusion along z: the walls). The bottom caps' edges are divided as OCC's mesher divides
    them (:data:`MESH_LINEAR_MM`, :data:`MESH_ANGULAR_RAD`) and the outline extruded: the same facets as
    meshing the solid, a fraction of the time for a gear's 84 tooth flanks. The outline's area must be the
    bottom caps' (OCC's exact area), else the solid is meshed as any other.
    """
    import manifold3d
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepGProp import BRepGProp
    from OCP.GeomAbs import GeomAbs_Cylinder, GeomAbs_Plane, GeomAbs_SurfaceOfExtrusion
    from OCP.GProp import GProp_GProps

    caps: list[tuple[float, Any]] = []
    for face in solid.faces():
        surf = BRepAdaptor_Surface(face.wrapped)
        kind = surf.GetType()
        if kind == GeomAbs_Plane:
            n = surf.Plane().Axis().Direction()
            if abs(abs(n.Z()) - 1.0) < 1e-9:
                caps.append((surf.Plane().Location().Z(), face))
                continue
            if abs(n.Z()) > 1e-9:
                return None  # a wall that leans
        elif kind == GeomAbs_Cylinder:
            if abs(abs(surf.Cylinder().Axis().Direction().Z()) - 1.0) > 1e-9:
                return None
        elif kind == GeomAbs_SurfaceOfExtrusion:
            if abs(abs(surf.Direction().Z()) - 1.0) > 1e-9:
                return None
        else:
            return None
    heights = sorted({round(z, 6) for z, _ in caps})
    if len(heights) != 2:
        return None
    lo, hi = heights
    outlines = [ring for z, face in caps if round(z, 6) == lo for ring in _cap_outline(face)]
    if not outlines:
        return None
    section = manifold3d.CrossSection(outlines, manifold3d.FillRule.EvenOdd)
    # The outline must be the caps' (OCC's exact area): the solid's volume is then the prism's.
    exact = 0.0
    for z, face in caps:
        if round(z, 6) == lo:
            props = GProp_GProps()
            BRepGProp.SurfaceProperties_s(face.wrapped, props)
            exact += props.Mass()
    # Each chord cuts off at most its length times the sag allowed: the outline's length times that, in all
    # (a hole left out of the outline, 2 mm across or more, is past it).
    perimeter = sum(float(np.sum(np.linalg.norm(np.diff(np.array(r + r[:1]), axis=0), axis=1))) for r in outlines)
    if exact <= 0 or abs(section.area() - exact) > perimeter * MESH_LINEAR_MM + 1e-6 * exact:
        return None
    return manifold3d.Manifold.extrude(section, hi - lo).translate((0.0, 0.0, lo))


@dataclass(frozen=True)
class Fit:
    """An intended contact, verified rather than skipped.

    Attributes:
        a: The shaft (axle, crank shaft, pin) or the first part of the pair.
        b: The holder (the part with the hole) or the second part.
        kind: ``keyed`` (a D-hole on a D-shaft), ``free`` (turns in a clearance hole), ``bearing`` (the
            plate carrying an axle), ``set_screw`` (a stock pulley's hub), ``pivot`` / ``bond`` (pins),
            ``mesh`` (gears), ``belt`` (a belt on its pulley or idler), ``bevel``, ``frame`` (a tie rod through a
            body plate), ``slot`` (an idler's stud in its plate's slot), ``thread`` (a nut on its tie rod or
            stud), ``clamp`` (a washer between a plate and its nut, the stack on a stud),
            ``tab`` (a foot's tabs in the base's slots).
        ring: True when the holder's material round the shaft is verified (laser parts).
    """

    a: str
    b: str
    kind: str
    ring: bool


def fits(mech: Mechanism, inst: list[Instance]) -> list[Fit]:
    """Every intended contact of the assembly, from the mechanism's joints and axles."""
    by_id = {i.id: i for i in inst}
    laser = {p.id for p in mech.parts_of(LaserPart)} | {i.id for i in inst if i.kind == "body_plate"}
    out: dict[frozenset[str], Fit] = {}

    def add(a: str, b: str, kind: str, ring: bool = True) -> None:
        if a in by_id and b in by_id and a != b:
            out.setdefault(frozenset((a, b)), Fit(a, b, kind, ring and b in laser))

    for i in inst:
        if i.axle and i.axle != i.id and i.kind not in ("pin", "belt", "hex_nut", "washer"):
            p = mech.get_part(i.id)
            kind = ("keyed" if p is not None and keyed(p) else
                    "set_screw" if p is not None and turns_with_axle(p) else
                    "bevel" if isinstance(p, BevelPair) else "free")
            add(i.axle, i.id, kind)
    # An axle turns in the plate that carries it: the body plate, or a link plate. A fixed root bone's link
    # plate lies on the body plate, and every axle in it passes through a hole in the body plate too.
    on_body = {j.child for j in mech.joints_of(Rigid) if j.parent == "body"}
    # A bushing is glued in its plate, its axle turning in it (a spacer on its axle: a free fit, above).
    bushes = {q.axle: q for q in mech.parts_of(Spacer) if q.in_plate}
    for q in bushes.values():
        for holder in (q.in_plate, *(q.through or ())):  # glued in its plate (and through a part bonded on it)
            add(q.id, holder, "bond")
        for holder in q.through or ():  # the rod inside the sleeve there: the sleeve's wall is their gap
            add(q.axle, holder, "through", ring=False)
    for ax in mech.parts_of(Axle):
        if ax.limb is None:
            continue
        if ax.carrier == "body" or ax.carrier in on_body:
            # Bushed, the rod passes through the plate inside its bushing: no bearing of its own there, and
            # the bushing's wall between them is their gap by design (overlap is still measured).
            add(ax.id, f"{ax.limb}/body_plate", "through" if ax.id in bushes else "bearing",
                ring=ax.id not in bushes)
        if ax.carrier != "body":
            # Bushed, the rod turns in its sleeve where the sleeve passes through the plate.
            plate = mech.get_part(f"{ax.carrier}/plate")
            q = bushes.get(ax.id)
            inside = (q is not None and plate is not None and float(q.z_mm[0]) < float(plate.z_mm[1]) - 1e-6
                      and float(q.z_mm[1]) > float(plate.z_mm[0]) + 1e-6)
            add(ax.id, f"{ax.carrier}/plate", "through" if inside else "bearing", ring=not inside)
    for pin in mech.parts_of(Pin):
        for q in pin.joins:
            add(pin.id, q, pin.fit)
        if pin.reaches:  # on into the plate bonded on its rocker: held there like a bond pin
            add(pin.id, pin.reaches, "bond")
    for j in mech.joints_of(Mesh):
        out.setdefault(frozenset((j.parent, j.child)), Fit(j.parent, j.child, "mesh", False))
    # A cam's roller runs between its inner cam and its ring (a running fit: cam_contacts says it runs there).
    # Its pin passes through the roller's bore in the track's layer: the roller's wall is their gap by design
    # (as a bushing's is between its rod and its plate), their overlap still measured.
    for j in mech.joints_of(Cam):
        pin = next((p for p in mech.parts_of(Pin) if j.roller in p.joins), None)
        for q in mech.parts_of(CamPlate):
            if q.track == j.parent and q.role != "back":
                add(j.roller, q.id, "cam", ring=False)
                if pin is not None:
                    add(pin.id, q.id, "through", ring=False)

    for belt in mech.parts_of(Belt):
        for q in belt.pulleys:
            out.setdefault(frozenset((belt.id, q)), Fit(belt.id, q, "belt", False))
    # A tensioner: its idler in the belt, its stud in the plate's slot (a slot has no ring of wood round the
    # stud to verify: its washers clamp the plate), the stack on the stud clamped by its nuts.
    for idler in mech.parts_of(Idler):
        add(idler.belt, idler.id, "belt", ring=False)
    for stud in mech.parts_of(Stud):
        for plate in stud.plates:
            add(stud.id, plate, "slot", ring=False)
        stack = [q.id for q in mech.on_axle(stud.id)]
        for f in (f"{stud.id}/washers", f"{stud.id}/nuts"):
            for q in stack:
                add(f, q, "clamp")
    # The crank shaft runs through the body plates across its axis (a mitre pair's limb, and a limb in another
    # plane with nothing to drive, has none of it there).
    axis = np.asarray(mech.crank.axis, dtype=float)
    across = {lb.name for lb in mech.limbs
              if abs(float(np.asarray(lb.normal, dtype=float) @ axis)) > 0.999 * float(np.linalg.norm(axis))}
    bevel_limbs = {p.limb for p in mech.parts_of(BevelPair)}
    for i in inst:
        if i.kind == "body_plate" and i.limb not in bevel_limbs and i.limb in across:
            add("crank/shaft", i.id, "free")
        if i.kind == "bevel_pair":
            add("crank/shaft", i.id, "bevel")
    # The frame: a tie rod passes free through each plate it joins, its nuts are on its thread; the base's
    # slots hold the feet's tabs.
    for rod in mech.parts_of(TieRod):
        for plate in rod.plates:
            add(rod.id, plate, "frame")
    for b in mech.parts_of(BearingPlate):  # an axle's second bearing; the crank shaft passes through
        for aid in b.axles:
            add(aid, b.id, "bearing")
        if b.crank is not False:  # not a mitre bracket
            add("crank/shaft", b.id, "free")
        if b.against:
            add(b.id, b.against, "clamp")
    for f in mech.parts_of(RodFitting):
        add(f.rod, f.id, "thread" if isinstance(f, Nut) else "free")
        # A plate is clamped between its washers and nuts, a washer between the plate's face and its nut.
        if not isinstance(f, Nut):
            add(f.id, f"{f.rod}/nuts", "clamp")
        for plate in mech.part(f.rod).plates:
            add(f.id, plate, "clamp")
    for b in mech.parts_of(BasePlate):
        for limb in tuple(b.feet) + tuple(g for g, _, _ in (b.side_feet or ())):
            # A foot of a limb's body plate, or of a plate of its own (a mitre bracket's id has its limb's first).
            add(limb if "/" in limb else f"{limb}/body_plate", b.id, "tab")
    for f in mech.parts_of(RubberFoot):  # stuck under the base
        add(f.id, f.plate, "bond", ring=False)
    return list(out.values())


def unrealised_joints(mech: Mechanism) -> list[dict[str, str]]:
    """Joints of the kinematic graph with no physical feature of their kind.

    A four-bar needs a pivot pin at each end of its coupler; a rocker's mount, bond pins to the link plate; a
    belt drive, a belt round both pulleys; a cam, a roller on a pin of its follower running in its track; a
    ``fixed`` joint between two parts, one axle that both turn with (keyed, or a pulley's set screw), or bond
    pins through both (a cam's ring on its back disc).
    """
    pins = {frozenset(p.joins): p.fit for p in mech.parts_of(Pin)}
    belts = {frozenset(b.pulleys) for b in mech.parts_of(Belt)}

    bad = []
    for j in mech.joints:
        why = ""
        if isinstance(j, FourBar):
            for end in (j.parent, j.child):
                if pins.get(frozenset((end, j.coupler))) != "pivot":
                    why = f"no pivot pin joins {end} and {j.coupler}"
        elif isinstance(j, Mount):
            if pins.get(frozenset((j.parent, f"{j.child}/plate"))) != "bond":
                why = f"nothing bonds {j.parent} to {j.child}/plate"
        elif isinstance(j, BeltDrive):
            if frozenset((j.parent, j.child)) not in belts:
                why = f"no belt runs on {j.parent} and {j.child}"
        elif isinstance(j, Rigid):
            # A fixed bone's plate lies on its parent's plate: bond pins through both, or (a fixed root plate
            # with a module on it) two or more of its axles run on through the body plate.
            child = f"{j.child}/plate"
            parent = f"{j.child.split('/')[0]}/body_plate" if j.parent == "body" else f"{j.parent}/plate"
            through = [ax for ax in mech.parts_of(Axle) if ax.carrier == j.child] if j.parent == "body" else []
            if pins.get(frozenset((child, parent))) != "bond" and len(through) < 2:
                why = f"nothing fixes {child} to {parent} (no bond pins, fewer than two axles through both)"
        elif isinstance(j, Cam):
            roller = mech.get_part(j.roller)
            if pins.get(frozenset((j.child, j.roller))) != "pivot" or roller is None or roller.track != j.parent:
                why = f"no roller on a pin of {j.child} runs in {j.parent}'s track"
        elif isinstance(j, Fixed) and not mech.has_link(j.parent):
            a, b = mech.part(j.parent), mech.part(j.child)
            if pins.get(frozenset((a.id, b.id))) == "bond":
                pass  # pinned together (a cam's ring on its back disc)
            elif a.axle is None or a.axle != b.axle or not (turns_with_axle(a) and turns_with_axle(b)):
                why = f"{j.parent} and {j.child} do not turn with one axle"
        if why:
            bad.append({"joint": j.kind, "parent": j.parent, "child": j.child, "why": why})
    return bad


STAND = "frame/base"
MIN_SUPPORT_SPAN_MM = 15.0  # an axle's bearings' outer faces at least this far apart, or it turns in a bushing


def unsupported_axles(mech: Mechanism, fit_list: list[Fit], catalog: Any = None) -> list[dict[str, Any]]:
    """Limb axles that could tilt in their bearings: neither in a bushing (a sleeve glued into its plate) long
    enough to hold them upright nor in plates whose outer faces are ``MIN_SUPPORT_SPAN_MM`` apart along it (a
    3 mm plate alone lets a rod with a belt on it lean some degrees).

    Each ``bearing`` fit's holder is a plate in the axle's limb (its body plate, a link plate, a bearing
    plate, a mitre bracket), at its heights along the limb's normal. A bushing holds its rod when the rod
    leans no more than ``MAX_BUSHING_TILT_DEG`` in it (its tube's bore clearance over its length, from the
    ``catalog``; by default the shipped one).

    Returns:
        One row per such axle: its id, its bearings, their span (or the bushing's length) in mm, how far it
        can lean where that is known, and why.
    """
    from solver.mechanism.build import MAX_BUSHING_TILT_DEG, bushing_tilt_deg

    T = float(mech.sheet.thickness_mm)
    catalog = catalog if catalog is not None else load_catalog(None)
    bushes = {q.axle: q for q in mech.parts_of(Spacer) if q.in_plate}
    bearings: dict[str, list[str]] = {}
    for f in fit_list:
        if f.kind == "bearing":
            bearings.setdefault(f.a, []).append(f.b)
    out = []
    for ax in mech.parts_of(Axle):
        if ax.limb is None:
            continue
        bush = bushes.get(ax.id)
        if bush is not None:
            length = float(bush.z_mm[1]) - float(bush.z_mm[0]) if bush.z_mm is not None else 0.0
            tilt = bushing_tilt_deg(catalog.get(bush.catalog_id), float(ax.diameter_mm), length)
            if tilt > MAX_BUSHING_TILT_DEG + 1e-6:
                out.append({"axle": ax.id, "bearings": [bush.id], "span_mm": round(length, 2),
                            "tilt_deg": round(tilt, 2),
                            "why": f"its bushing {bush.id} is {length:g} mm long: the rod can lean {tilt:.1f} deg "
                                   f"(at most {MAX_BUSHING_TILT_DEG:g})"})
            continue
        zs = []
        for b in bearings.get(ax.id, []):
            p = mech.get_part(b)
            if b.endswith("/body_plate"):
                zs.append((0.0, T))
            elif p is not None and p.z_mm is not None:
                zs.append((float(p.z_mm[0]), float(p.z_mm[1])))
        span = max(z[1] for z in zs) - min(z[0] for z in zs) if zs else 0.0
        if span < MIN_SUPPORT_SPAN_MM - 1e-6:
            held = ", ".join(sorted(bearings.get(ax.id, []))) or "no bearing"
            out.append({"axle": ax.id, "bearings": sorted(bearings.get(ax.id, [])), "span_mm": round(span, 2),
                        "why": f"in no bushing, and its bearings ({held}) span {span:g} mm "
                               f"(at least {MIN_SUPPORT_SPAN_MM:g})"})
    return out


def loose_parts(inst: list[Instance], fit_list: list[Fit]) -> list[str]:
    """Parts that no chain of modelled contacts holds to the stand (``frame/base``), sorted.

    Every fit but a mesh holds its two parts together (a shaft in its hole, a pin, a bond, a clamp, a thread, a
    tab in its slot); a belt is held by its pulleys and idler but holds nothing itself, and two meshing gears
    hold each other nowhere. Without a stand every part is loose.
    """
    ids = {i.id for i in inst}
    belts = {i.id for i in inst if i.kind == "belt"}
    nbr: dict[str, set[str]] = {}
    for f in fit_list:
        if f.kind == "mesh":
            continue
        for a, b in ((f.a, f.b), (f.b, f.a)):
            if a not in belts:  # nothing hangs on a belt
                nbr.setdefault(a, set()).add(b)
    seen = {STAND} if STAND in ids else set()
    todo = list(seen)
    while todo:
        for q in nbr.get(todo.pop(), ()):
            if q not in seen:
                seen.add(q)
                todo.append(q)
    return sorted(ids - seen)


SHAFT_KINDS = frozenset({"axle", "tie_rod", "pin", "stud"})  # parts along whose axis a holder may turn
# Still parts that must be fixed, not merely hung: the plates of the frame and the stand (and a still limb's).
FIXED_KINDS = frozenset({"body_plate", "bearing_plate", "base_plate", "link_plate", "shoulder_plate"})
SAME_AXIS_MM = 1.0  # two shafts whose axes are parallel and closer than this are one axis


def wobbly_parts(inst: list[Instance], fit_list: list[Fit]) -> list[str]:
    """Still plates that the stand holds on one axis only, so they can swing about it, sorted.

    :func:`loose_parts` asks whether a chain of contacts reaches a part; a plate hung on one shaft is reached
    and still free to turn about it (a body plate on the crank shaft alone, its tie rods left out). A plate
    that never moves is fixed when it sits in the stand's slots (a tab fit) or when shafts on at least two
    different axes pass through it (a tie rod, an axle, a pin: any fit; a bond's two pins, one part, are two)
    whose place the stand already fixes (each passes through a part already fixed). The stand, ``frame/base``, is fixed. Parts that move are
    not asked (their joints are :func:`unrealised_joints`' to check).
    """
    by_id = {i.id: i for i in inst}
    if STAND not in by_id:
        return []

    def still(i: Instance) -> bool:
        return bool(np.ptp(np.asarray(i.matrices), axis=0).max() < 1e-6)

    todo = {i.id for i in inst if i.kind in FIXED_KINDS and i.id != STAND and still(i)}
    fixed = {STAND}
    located: set[str] = set()  # shafts whose axis the fixed parts hold
    through: dict[str, list[str]] = {}  # plate -> shafts through it
    tabs: dict[str, set[str]] = {}
    for f in fit_list:
        a, b = by_id.get(f.a), by_id.get(f.b)
        if a is None or b is None:
            continue
        if f.kind == "tab":
            tabs.setdefault(f.a, set()).add(f.b)
            tabs.setdefault(f.b, set()).add(f.a)
        for shaft, holder in ((a, b), (b, a)):
            if shaft.kind in SHAFT_KINDS and holder.kind not in SHAFT_KINDS:
                through.setdefault(holder.id, []).append(shaft.id)

    def shaft_axes(sid: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """A point on each of the shaft's axes and their direction (a bond's pins are one part, a solid each)."""
        i = by_id[sid]
        m = np.asarray(i.matrices[0])
        d = m[:3, 2] / np.linalg.norm(m[:3, 2])
        solids = i.solid.solids() if hasattr(i.solid, "solids") else [i.solid]
        if len(solids) < 2:
            return [(m[:3, 3], d)]
        return [(m[:3, :3] @ np.array(tuple(q.center())) + m[:3, 3], d) for q in solids]

    def axes(shafts: list[str]) -> int:
        """How many different axes the shafts lie on."""
        seen: list[tuple[np.ndarray, np.ndarray]] = []
        for sid in shafts:
            for p, d in shaft_axes(sid):
                if not any(abs(abs(float(d @ e)) - 1.0) < 1e-6 and np.linalg.norm(np.cross(p - q, e)) < SAME_AXIS_MM
                           for q, e in seen):
                    seen.append((p, d))
        return len(seen)

    grew = True
    while grew:
        grew = False
        for pid in fixed:
            located.update(through.get(pid, ()))
        for pid in sorted(todo - fixed):
            if tabs.get(pid, set()) & fixed or axes([s for s in through.get(pid, ()) if s in located]) >= 2:
                fixed.add(pid)
                grew = True
    return sorted(todo - fixed)


def holds_on_axle(p: Any) -> bool:
    """True when a part holds its place along its axle by itself (a collar, a set-screw pulley) or is a part
    keyed to its axle and glued on."""
    return holds_place(p) or bool(p.glued and keyed(p))


def unheld_axles(mech: Mechanism, inst: list[Instance], mans: list[Any]) -> list[dict[str, str]]:
    """Module axles whose stack is not held together, read off the placed solids' heights along the axle, and the
    crank shaft if no collar pair holds it along its axis.

    Along an axle its parts and the plate it stands in must follow each other with no gap (spacers fill the
    gaps) except between two parts that hold themselves, two that touch must not turn against each other
    (their motion over the sampled angles says so, or both turn with the axle), each end of the stack must be
    a part that holds itself (:func:`holds_on_axle`), and the axle must reach through everything on it (a collar on a
    short axle holds nothing).
    """
    by_id = {i.id: k for k, i in enumerate(inst)}
    heights: dict[str, tuple[float, float]] = {}

    def height(k: int) -> tuple[float, float]:
        """The solid's extent along its limb's normal from the limb's plane, at the first sampled angle."""
        i = inst[k]
        if i.id not in heights:
            lb = mech.limb(i.limb)
            v = np.asarray(mans[k].to_mesh().vert_properties, dtype=float)[:, :3]
            w = v @ i.matrices[0][:3, :3].T + i.matrices[0][:3, 3]
            h = (w - np.asarray(lb.origin_mm, dtype=float)) @ np.asarray(lb.normal, dtype=float)
            heights[i.id] = (round(float(h.min()), 4), round(float(h.max()), 4))
        return heights[i.id]

    eps = 1e-3
    out = []
    on_body = {j.child for j in mech.joints_of(Rigid) if j.parent == "body"}
    for ax in mech.parts_of(Axle):
        if ax.limb is None or ax.module is None or ax.id not in by_id:
            continue
        plate = f"{ax.limb}/body_plate" if ax.carrier == "body" else f"{ax.carrier}/plate"
        plates = {plate}
        if ax.carrier in on_body:
            plates.add(f"{ax.limb}/body_plate")  # a fixed root link's axles pass through the body plate too
        items = sorted((height(k), i.id) for k, i in enumerate(inst)
                       if i.id != ax.id and i.limb == ax.limb and (i.axle == ax.id or i.id in plates)
                       and i.kind != "belt")
        if not items:
            continue
        why = ""
        every = np.arange(inst[by_id[ax.id]].matrices.shape[0])
        # Each part against the one reaching highest before it: a bushing reaches through its plate and beyond.
        reach = items[0]
        for zb, b in items[1:]:
            (za, a), reach = reach, max(reach, (zb, b), key=lambda it: it[0][1])
            pa, pb = mech.get_part(a), mech.get_part(b)
            if zb[0] - za[1] > eps and not (pa is not None and pb is not None and holds_on_axle(pa) and holds_on_axle(pb)):
                why = f"nothing fills the {zb[0] - za[1]:.1f} mm between {a} and {b}"
                break
            # Face to face, they must not turn against each other (a spacer washer goes between those).
            together = pa is not None and pb is not None and turns_with_axle(pa) and turns_with_axle(pb)
            if (zb[0] - za[1] <= eps and not isinstance(pa, Spacer) and not isinstance(pb, Spacer)
                    and not together and not _rigid(inst[by_id[a]], inst[by_id[b]], every)):
                why = f"{a} and {b} turn against each other face to face (no spacer between)"
                break
        lo, hi = height(by_id[ax.id])
        for end, (_, pid) in (("lower", items[0]), ("upper", items[-1])):
            q = mech.get_part(pid)
            if pid in plates and ax.glued:
                continue  # a pivot glued into the plate it stands in
            if isinstance(q, Spacer) and q.in_plate:
                continue  # a bushing glued into its plate holds its place
            if any(_bears_on(mech, inst, mans, by_id, ax, lo if end == "lower" else hi, end == "lower", c)
                   for c in ax.ends_on or ()):
                continue  # the rod's end bears on a part fixed to its plate
            if not why and (q is None or not holds_on_axle(q)):
                why = f"nothing holds its {end} end ({pid})"
        if not why and (items[0][0][0] < lo - eps or items[-1][0][1] > hi + eps):
            end = items[0][1] if items[0][0][0] < lo - eps else items[-1][1]
            why = f"the axle ({lo:.1f} to {hi:.1f} mm) does not reach through {end}"
        if why:
            out.append({"axle": ax.id, "why": why})
    # The collars on each shaft (a crank shaft, a pin), read off the solids.
    collars: dict[str, list[int]] = {}
    for k, i in enumerate(inst):
        if i.kind == "collar" and i.axle:
            collars.setdefault(i.axle, []).append(k)
    # The crank shaft turns in many plates: a collar against each face of one of them holds it along its axis.
    held = False
    for limb in {inst[k].limb for k in collars.get("crank/shaft", []) if inst[k].limb}:
        plate = by_id.get(f"{limb}/body_plate")
        if plate is None:
            continue
        p0, p1 = height(plate)
        mine = [height(k) for k in collars["crank/shaft"] if inst[k].limb == limb]
        held = held or (any(abs(z0 - p1) < 0.01 for z0, _ in mine) and any(abs(p0 - z1) < 0.01 for _, z1 in mine))
    if "crank/shaft" in by_id and not held:
        out.append({"axle": "crank/shaft", "why": "nothing holds it along its axis (a collar against each face "
                                                  "of one plate it turns in)"})
    out += _unheld_drive_axles(mech, inst, by_id, height)
    # A coupler turns on two parallel pins set in its crank and rocker: a retaining washer on one pin's end,
    # against the coupler's face away from the part the pin is set in, holds it on both.
    for cup in mech.parts_of(CouplerBar):
        if cup.id not in by_id:
            continue
        zc = height(by_id[cup.id])
        held_by = []
        for pin in mech.parts_of(Pin, cup.limb):
            if pin.fit != "pivot" or cup.id not in pin.joins or pin.id not in by_id or pin.joins[0] not in by_id:
                continue
            zs, zp = height(by_id[pin.joins[0]]), height(by_id[pin.id])
            up = zs[0] + zs[1] < zc[0] + zc[1]  # the pin's part is below the coupler: the washer goes on top
            for k in collars.get(pin.id, []):
                zr = height(k)
                against = abs(zr[0] - zc[1]) < 0.01 if up else abs(zr[1] - zc[0]) < 0.01
                if against and zp[0] <= zr[0] + eps and zp[1] >= zr[1] - eps:
                    held_by.append(inst[k].id)
        if not held_by:
            out.append({"axle": cup.id, "why": "nothing keeps the coupler on its pins (no retaining washer on a "
                                               "pin's end against it)"})
    return out


def _unheld_drive_axles(mech: Mechanism, inst: list[Instance], by_id: dict[str, int],
                        height: Callable[[int], tuple[float, float]]) -> list[dict[str, str]]:
    """A mitre pair's output axle (a limb's drive axle, no module's) turns in its bearings (the body plate, a
    bracket) and carries parts that hold themselves on it (the gear on its hub's set screw, a set-screw
    pulley). It is held along its length when, against each face of one bearing, a part that holds itself
    sits (directly, or over one spacer washer), and the axle reaches through them."""
    eps = 1e-3
    out = []
    for bevel in mech.parts_of(BevelPair):
        ax = mech.get_part(bevel.axle)
        if not isinstance(ax, Axle) or ax.id not in by_id or bevel.limb is None:
            continue
        bearings = {f"{bevel.limb}/body_plate"} | {b.id for b in mech.parts_of(BearingPlate, bevel.limb)
                                                    if ax.id in b.axles}
        stack = sorted((height(by_id[i.id]), i.id) for i in inst
                       if (i.axle == ax.id and i.id != ax.id and i.kind != "belt") or i.id in bearings)
        loose = [pid for _, pid in stack if pid not in bearings and not isinstance(mech.get_part(pid), Spacer)
                 and not holds_on_axle(mech.part(pid))]
        if loose:
            out.append({"axle": ax.id, "why": f"nothing holds {loose[0]} on it"})
            continue
        lo, hi = height(by_id[ax.id])

        def stop(k: int, step: int, face: float) -> bool:
            """A self-holding part against ``face`` from stack item ``k`` on (over one spacer washer)."""
            for _ in range(2):
                k += step
                if not 0 <= k < len(stack):
                    return False
                (z0, z1), pid = stack[k]
                q = mech.part(pid)
                # The axle reaches through a collar or washer, and into a geared hub (a mitre pair's shaft
                # gear reaches further, round the crank shaft).
                inside = (z0 >= lo - eps and z1 <= hi + eps) if isinstance(q, (Collar, Spacer)) else \
                    (z1 > lo + eps and z0 < hi - eps)
                if abs((z1 if step < 0 else z0) - face) > eps or not inside:
                    return False
                if holds_on_axle(q):
                    return True
                if not isinstance(q, Spacer):
                    return False
                face = z0 if step < 0 else z1
            return False

        if not any(pid in bearings and stop(k, -1, z[0]) and stop(k, 1, z[1]) for k, (z, pid) in enumerate(stack)):
            out.append({"axle": ax.id, "why": "nothing holds it along its length (a part fixed on it against "
                                              "each face of one plate it turns in)"})
    return out


def _bears_on(mech: Mechanism, inst: list[Instance], mans: list[Any], by_id: dict[str, int], ax: Axle, z: float,
             below: bool, pid: str) -> bool:
    """True when part ``pid`` keeps its place relative to ``ax``'s plate and its solid (with the pins pressed
    into it) covers the rod's end (height ``z`` along the limb's normal, facing down when ``below``): a thin
    disc just beyond the end lies in their meshes."""
    import manifold3d

    if pid not in by_id:
        return False
    k, a = by_id[pid], by_id[ax.id]
    plate = f"{ax.limb}/body_plate" if ax.carrier == "body" else f"{ax.carrier}/plate"
    every = np.arange(inst[a].matrices.shape[0])
    if plate in by_id and not _rigid(inst[by_id[plate]], inst[k], every):
        return False
    lb = mech.limb(ax.limb)
    o, n = np.asarray(lb.origin_mm, dtype=float), np.asarray(lb.normal, dtype=float)
    p0 = inst[a].matrices[0][:3, 3]
    on_plane = p0 - n * float((p0 - o) @ n)
    x = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    start = z - 0.25 if below else z + 0.05
    m = np.column_stack([x, np.cross(n, x), n, on_plane + n * start])
    disc = manifold3d.Manifold.cylinder(0.2, 0.9 * float(ax.diameter_mm) / 2, circular_segments=24).transform(m)
    part = mans[k].transform(inst[k].matrices[0][:3, :])
    for pin in mech.parts_of(Pin, ax.limb):  # pins pressed into it, flush with its face, count as its face
        if pin.joins[0] == pid and pin.id in by_id:
            part = part + mans[by_id[pin.id]].transform(inst[by_id[pin.id]].matrices[0][:3, :])
    return float((part ^ disc).volume()) >= 0.9 * float(disc.volume())


def _box_gaps(box_a: np.ndarray, box_b: np.ndarray, ma: np.ndarray, mb: np.ndarray) -> np.ndarray:
    """A lower bound on the distance between two parts at each of their placements ``ma``, ``mb`` (k, 4, 4).

    The gap between their local bounding boxes so placed, along the best of the 15 axes that can part two
    boxes (the separating-axis test): along any unit axis the gap between two shapes' projections is at most
    their distance, and each part lies in its box.
    """
    ra, rb = ma[:, :3, :3], mb[:, :3, :3]
    ca = ra @ box_a.mean(axis=0) + ma[:, :3, 3]
    cb = rb @ box_b.mean(axis=0) + mb[:, :3, 3]
    ea, eb = np.swapaxes(ra, 1, 2), np.swapaxes(rb, 1, 2)  # (k, box axis, xyz)
    axes = np.concatenate([ea, eb, np.cross(ea[:, :, None, :], eb[:, None, :, :]).reshape(-1, 9, 3)], axis=1)
    norm = np.linalg.norm(axes, axis=2)
    real = norm > 1e-6  # the cross product of two parallel box axes is no axis
    axes = axes / np.where(real, norm, 1.0)[..., None]
    apart = np.abs(np.matmul(axes, (cb - ca)[:, :, None])[..., 0])
    reach_a = np.abs(np.matmul(axes, ra)) @ ((box_a[1] - box_a[0]) / 2)
    reach_b = np.abs(np.matmul(axes, rb)) @ ((box_b[1] - box_b[0]) / 2)
    return np.where(real, apart - reach_a - reach_b, -np.inf).max(axis=1)


def _boxes(inst: Instance, local_box: np.ndarray) -> np.ndarray:
    """World AABBs (n, 2, 3) of a part at every angle from its local box corners."""
    lo, hi = local_box
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = np.einsum("nij,kj->nki", inst.matrices, corners)[:, :, :3]
    return np.stack([w.min(axis=1), w.max(axis=1)], axis=1)


def part_manifolds(inst: list[Instance]) -> list[Any]:
    """Each part's closed mesh (``manifold3d.Manifold``) in its own frame, one per instance.

    Instances that share one solid (parts of one size) share its mesh.

    Raises:
        InfeasibleDesignError: A solid that does not mesh closed (an invalid solid), naming its part.
    """
    import tempfile

    from cadgen_base.errors import InfeasibleDesignError

    done: dict[int, Any] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for i in inst:
            if id(i.solid) not in done:
                try:
                    done[id(i.solid)] = _manifold(i.solid, scratch)
                except ValueError as exc:
                    raise InfeasibleDesignError(f"invalid solids: {i.id} ({exc})") from None
    return [done[id(i.solid)] for i in inst]


def check_collisions(mech: Mechanism, fab: Fabrication | None = None, samples: int = 360,
                     min_clearance_mm: float | None = None, instances: list[Instance] | None = None,
                     manifolds: list[Any] | None = None, use_sections: bool = True,
                     every_angle: bool = False) -> CollisionReport:
    """Check every pair of parts that may not touch, at ``samples`` crank angles over one turn.

    Args:
        mech: The mechanism.
        fab: Fabrication settings (hole clearances, bar widths).
        samples: Crank angles, evenly over one turn.
        min_clearance_mm: Pairs in relative motion closer than this (less :data:`CLEARANCE_SLACK_MM`) fail
            (default: the mechanism's ``layout.clearance_mm``, which its layout kept).
        instances: Parts already placed at exactly those angles (from
            :func:`cadgen.cad.part_instances`), to avoid making the solids twice.
        manifolds: Their meshes from :func:`part_manifolds`, to tessellate only once.
        use_sections: Measure two prisms with parallel axes by their sections (2-D); False: every pair by
            its meshes (3-D), as a test does to show both give one report.
        every_angle: Measure every pair at every angle it may meet at (no pair measured once or at a few
            angles because its shape to the other never changes, none passed over where its bounding boxes
            lie apart), as a test does to show the shortcuts change nothing.
    """
    t0 = time.perf_counter()
    fab = fab or Fabrication()
    angles = 2 * math.pi * np.arange(samples) / samples
    inst = instances if instances is not None else part_instances(mech, fab, simulate(mech, angles))
    mans = manifolds if manifolds is not None else part_manifolds(inst)
    local = [np.array(m.bounding_box()).reshape(2, 3) for m in mans]
    boxes = [_boxes(i, b) for i, b in zip(inst, local)]
    fit_list = fits(mech, inst)
    fit_of = {frozenset((f.a, f.b)): f for f in fit_list}
    pairs_checked = 0
    candidates: list[tuple[int, int, np.ndarray]] = []
    clearance = float(mech.layout.clearance_mm if min_clearance_mm is None else min_clearance_mm)
    axial_need = min(clearance, AXIAL_CLEARANCE_MM)
    axial: set[int] = set()  # pairs of one limb in parallel layers that lie closer than the clearance
    margin = clearance
    all_boxes = np.stack(boxes) if boxes else np.zeros((0, samples, 2, 3))  # (part, angle, lo/hi, xyz)
    for a in range(len(inst)):
        # The boxes first, against every later part at once (a pair per call was most of a check's time).
        later = all_boxes[a + 1:]
        ba = all_boxes[a]
        hit_all = np.all((ba[None, :, 0] <= later[:, :, 1] + margin) & (later[:, :, 0] <= ba[None, :, 1] + margin),
                         axis=2)
        pairs_checked += len(later)
        for off in np.nonzero(hit_all.any(axis=1))[0]:
            b = a + 1 + int(off)
            ia, ib = inst[a], inst[b]
            if ia.limb and ia.limb == ib.limb and ia.z_range and ib.z_range:
                apart = max(ib.z_range[0] - ia.z_range[1], ia.z_range[0] - ib.z_range[1])
                # Parallel layers that do not overlap cannot meet; they keep the clearance along the normal
                # unless they lie closer than it (touching faces, a washer on a part, are no gap to keep).
                if apart >= -1e-9:
                    if not LAYER_CONTACT_MM < apart < clearance - CLEARANCE_SLACK_MM:
                        continue
                    axial.add(len(candidates))  # told apart below: they keep AXIAL_CLEARANCE_MM
            candidates.append((a, b, np.nonzero(hit_all[off])[0]))
    collisions = []
    near = []
    clearance_by_angle = np.full(samples, np.inf)
    by_angle: dict[int, list[int]] = {}
    for ci, (a, b, idx) in enumerate(candidates):
        for k in idx:
            by_angle.setdefault(int(k), []).append(ci)
    hits: dict[int, list[float]] = {}
    closest: tuple[str, str, float, float, bool] = ("", "", 0.0, math.inf, False)
    closest_axial = closest
    depth: dict[int, float] = {}
    vmax: dict[int, float] = {}
    # Pairs whose relative pose never changes (two parts on one link, a belt and the shaft beside it) have
    # the same gap at every angle: measured once. min_gap is the costly call, booleans are cheap.
    rigid = {ci for ci, (a, b, idx) in enumerate(candidates) if len(idx) > 1 and _rigid(inst[a], inst[b], idx)}
    # A pair that only turns about one member's own axis: a fit (a shaft in its round hole, a pulley in its
    # belt) has the same overlap at every angle, measured at a few; when that member is round about the axis
    # (a plain rod, a spacer, a washer: read off its mesh) the two keep one shape to each other and are
    # measured once, like a rigid pair.
    fitted = {ci for ci, (a, b, _) in enumerate(candidates) if frozenset((inst[a].id, inst[b].id)) in fit_of}
    search = margin * 2  # gaps are measured this far: enough to tell a pair too close, and to report some room
    prisms: dict[int, _Prism | None] = {}
    inverse: dict[int, np.ndarray] = {}

    def prism(i: int) -> _Prism | None:
        if id(mans[i]) not in prisms:
            prisms[id(mans[i])] = _prism(mans[i], search) if use_sections else None
        return prisms[id(mans[i])]

    roundness: dict[tuple[int, tuple[float, float]], bool] = {}

    def is_round(i: int, axis: tuple[float, float]) -> bool:
        key = (id(mans[i]), axis)
        if key not in roundness:
            roundness[key] = _round_about(mans[i], axis, prism(i))
        return roundness[key]

    spin: set[int] = set()
    steady: set[int] = set()
    for ci, (a, b, idx) in enumerate(candidates):
        if ci in rigid or len(idx) < 2:
            continue
        turning = [(i, axis) for i, other in ((a, b), (b, a)) for axis in _own_axes(inst[i], mans[i])
                   if _spins(inst[i], inst[other], axis)]
        if any(is_round(i, axis) for i, axis in turning):
            steady.add(ci)
        elif turning and ci in fitted:
            spin.add(ci)
    few = {int(k) for k in np.linspace(0, samples - 1, min(samples, SPIN_SAMPLES)).round()}
    # Angles at which a pair's bounding boxes, each in its own frame, lie farther apart than the search: the
    # parts do too, and their gap is the search (as the meshes' gap is reported), with no mesh to measure.
    far = np.zeros((len(candidates), samples), dtype=bool)
    if search > 0:
        for ci, (a, b, idx) in enumerate(candidates):
            far[ci, idx] = _box_gaps(local[a], local[b], inst[a].matrices[idx], inst[b].matrices[idx]) > search
    done: dict[int, tuple[float, float, float]] = {}
    for k, cis in sorted(by_angle.items()):
        moved: dict[int, Any] = {}

        def at(i: int) -> Any:  # each part is moved once per angle, whatever the number of pairs
            if i not in moved:
                moved[i] = mans[i].transform(inst[i].matrices[k][:3, :])
            return moved[i]

        for ci in cis:
            a, b, _ = candidates[ci]
            if ci in spin and k not in few and not every_angle:
                continue
            if ci in done:
                v, d, gap = done[ci]
                measured = None
            elif far[ci, k] and not every_angle:
                measured = (0.0, 0.0, math.inf if ci in fitted else search)
            else:
                pa, pb = prism(a), prism(b)
                measured = None
                if pa is not None and pb is not None:
                    if a not in inverse:
                        inverse[a] = np.linalg.inv(inst[a].matrices)
                    measured = _prism_pair(pa, pb, inverse[a][k] @ inst[b].matrices[k], ci in fitted, search)
            if measured is not None:
                v, d, gap = measured
                if (ci in rigid or ci in steady) and not every_angle:
                    done[ci] = (v, d, gap)
            elif ci not in done:
                ma, mb = at(a), at(b)
                # A pair that is no fit is apart when its gap is: the gap (which is 0 for touching, overlapping
                # or nested meshes) first, the boolean only when it is 0. A fit's overlap is always measured.
                gap = math.inf if ci in fitted else ma.min_gap(mb, search)
                inter = ma ^ mb if ci in fitted or gap <= 0.0 else None
                v = inter.volume() if inter is not None else 0.0
                if v > VOLUME_EPS_MM3:
                    bbx = np.array(inter.bounding_box()).reshape(2, 3)
                    d, gap = float(np.min(bbx[1] - bbx[0])), -math.inf
                else:
                    d = 0.0  # a fit's gap is its clearance by design, not a near miss
                if (ci in rigid or ci in steady) and not every_angle:
                    done[ci] = (v, d, gap)
            if v > VOLUME_EPS_MM3:
                hits.setdefault(ci, []).append(float(np.degrees(angles[k])))
                depth[ci] = max(depth.get(ci, 0.0), d)
                vmax[ci] = max(vmax.get(ci, 0.0), v)
                clearance_by_angle[k] = min(clearance_by_angle[k], -d)
                if -d < closest[3]:
                    closest = (inst[a].id, inst[b].id, float(np.degrees(angles[k])), -d, ci in rigid)
            elif ci in axial:
                if ci not in rigid and ci not in steady:
                    if gap < closest_axial[3]:
                        closest_axial = (inst[a].id, inst[b].id, float(np.degrees(angles[k])), float(gap), False)
                    if gap < axial_need - CLEARANCE_SLACK_MM:
                        near.append((inst[a].id, inst[b].id, float(np.degrees(angles[k])), float(gap)))
            elif ci not in rigid and ci not in steady:
                # Only pairs in relative motion have a clearance: two parts of one link (or a washer turning
                # about its own axis beside a bar of that link) keep one shape to each other, like two faces
                # of one part, and only their overlap counts.
                clearance_by_angle[k] = min(clearance_by_angle[k], gap)
                if gap < closest[3]:
                    closest = (inst[a].id, inst[b].id, float(np.degrees(angles[k])), float(gap), False)
                if gap < clearance - CLEARANCE_SLACK_MM:
                    near.append((inst[a].id, inst[b].id, float(np.degrees(angles[k])), float(gap)))
    for ci, hh in hits.items():
        a, b, _ = candidates[ci]
        f = fit_of.get(frozenset((inst[a].id, inst[b].id)))
        collisions.append(Collision(inst[a].id, inst[b].id, tuple(hh), depth[ci], vmax[ci], f.kind if f else None))
    collisions.sort(key=lambda c: -c.max_volume_mm3)
    near_by_pair: dict[tuple[str, str], dict[str, Any]] = {}
    for a, b, ang, gap in near:
        d = near_by_pair.setdefault((a, b), {"a": a, "b": b, "angles_deg": [], "min_gap_mm": gap})
        d["angles_deg"].append(ang)
        d["min_gap_mm"] = min(d["min_gap_mm"], gap)
    finite = clearance_by_angle[np.isfinite(clearance_by_angle)]
    # A ring is round its shaft's axis and a fit's shaft keeps its axis in its holder (rigid, or turning about
    # it: the overlaps above say so), so the ring's share is the same at every angle: measured at the first.
    fit_rows, unsupported = _verify_rings(fit_list, inst, mans, hits, candidates, 0, prism)
    cat = load_catalog(fab.catalog)
    bad_belts, untensioned = belt_fits(mech, cat)
    return CollisionReport(samples, len(inst), pairs_checked, len(candidates), tuple(collisions),
                           tuple(near_by_pair.values()), float(finite.min()) if finite.size else float("inf"),
                           tuple(float(x) for x in clearance_by_angle), time.perf_counter() - t0,
                           None if not math.isfinite(closest[3]) else
                           {"a": closest[0], "b": closest[1], "angle_deg": closest[2], "clearance_mm": closest[3],
                            "fixed_relative": closest[4]}, tuple(fit_rows), tuple(unsupported),
                           tuple(unrealised_joints(mech)), tuple(unheld_axles(mech, inst, mans)),
                           tuple(bad_belts), tuple(untensioned), clearance, search, axial_need,
                           None if not math.isfinite(closest_axial[3]) else
                           {"a": closest_axial[0], "b": closest_axial[1], "angle_deg": closest_axial[2],
                            "clearance_mm": closest_axial[3]}, tuple(loose_parts(inst, fit_list)),
                           tuple(unsupported_axles(mech, fit_list, cat)), tuple(wobbly_parts(inst, fit_list)),
                           tuple(cam_contacts(mech, inst, mans)))


CAM_CONTACT_ANGLES = 36  # crank angles (evenly over the turn) at which each cam's roller is measured in its track
CAM_CONTACT_SLACK_MM = 0.05  # the meshes' tessellation and the track's polygon, against the running clearance


def cam_contacts(mech: Mechanism, inst: list[Instance], mans: list[Any]) -> list[dict[str, Any]]:
    """Cam rollers that do not run in their track: measured on the solids, the roller's gap to the inner cam
    and to the ring must each be at most the running clearance (they overlap not at all: the fits say so), at
    evenly spaced angles of the instances' turn. A track cut off the path the kinematic model drives the
    follower along shows here (and as overlaps)."""
    by_id = {i.id: k for k, i in enumerate(inst)}
    n = inst[0].matrices.shape[0] if inst else 0
    rows = []
    for j in mech.joints_of(Cam):
        sides = [q.id for q in mech.parts_of(CamPlate) if q.track == j.parent and q.role != "back"]
        if j.roller not in by_id or any(q not in by_id for q in sides):
            rows.append({"cam": j.parent, "roller": j.roller, "why": "the roller or its track has no solid"})
            continue
        r = by_id[j.roller]
        limit = float(j.running_mm) + CAM_CONTACT_SLACK_MM
        worst: tuple[float, str, int] = (0.0, "", -1)
        for k in sorted({int(v) for v in np.linspace(0, n - 1, min(n, CAM_CONTACT_ANGLES)).round()}):
            mr = mans[r].transform(inst[r].matrices[k][:3, :])
            for q in sides:
                i = by_id[q]
                gap = float(mr.min_gap(mans[i].transform(inst[i].matrices[k][:3, :]), 4 * limit + 1.0))
                if gap > worst[0]:
                    worst = (gap, q, k)
        if worst[0] > limit:
            rows.append({"cam": j.parent, "roller": j.roller, "side": worst[1], "gap_mm": worst[0],
                         "limit_mm": limit, "sample": worst[2]})
    return rows


SPIN_SAMPLES = 8
# The check's meshes are the solids tessellated to MESH_LINEAR_MM; a gap the layout kept at exactly the clearance
# may read this much less.
CLEARANCE_SLACK_MM = 0.02
LAYER_CONTACT_MM = 0.01  # two layers of a limb closer than this along its normal touch: a face contact
# Along a limb's normal its layers are one spacer washer (the layer gap, at least the clearance) apart, and what
# stands proud in that gap (an axle's end with its push-on retainer, a pivot pin's end) keeps AXIAL_CLEARANCE_MM
# from the part sweeping over it: the retention's figure, asked by the check (a setting below it asks less).
# A ring of the holder's material round a shaft: from just outside the hole's clearance to this far out.
RING_INNER_MM, RING_OUTER_MM = 0.4, 1.5
# Share of that ring that must be the holder's material (the rest: a keyed hole's flat, polygon facets).
RING_MIN_SHARE = 0.8


def _own_axes(inst: Instance, m: Any) -> list[tuple[float, float]]:
    """Where a part's own axes may be, as (x, y) in its frame (each along its z axis).

    Its frame's origin (a wheel's or rod's centre), its round sections (a pin set off in its part's frame) and
    the middle of its mesh's box.
    """
    lo, hi = np.array(m.bounding_box()).reshape(2, 3)
    out = [(0.0, 0.0)] + [(float(x), float(y)) for x, y, _ in inst.sections]
    out.append((round(float(lo[0] + hi[0]) / 2, 6), round(float(lo[1] + hi[1]) / 2, 6)))
    return list(dict.fromkeys(out))


def _spins(shaft: Instance, holder: Instance, axis_xy: tuple[float, float] = (0.0, 0.0)) -> bool:
    """True when ``shaft``'s axis (its z axis through ``axis_xy``) stays put in ``holder``'s frame.

    The two then only turn against each other about that axis.
    """
    rel = np.linalg.solve(holder.matrices, shaft.matrices)
    origin = rel[:, :3, 3] + rel[:, :3, 0] * axis_xy[0] + rel[:, :3, 1] * axis_xy[1]
    axis = rel[:, :3, 2]
    return bool(np.abs(origin - origin[0]).max() < 1e-6 and np.abs(axis - axis[0]).max() < 1e-9)


# Turned by this much about its own axis, a round part's mesh must keep all but this share of its volume in
# itself: a rod's facets lose ~0.3 %, the flat of a D-shaft ~5 %, a pulley's teeth or a hex far more.
ROUND_TEST_DEG, ROUND_TOLERANCE = 47.0, 0.01


def _round_about(m: Any, axis_xy: tuple[float, float], prism: _Prism | None = None) -> bool:
    """True when the mesh ``m`` is round about its z axis through ``axis_xy`` (turning it changes nothing).

    A prism's section is turned instead of its mesh.
    """
    x, y = axis_xy
    lo, hi = np.array(m.bounding_box()).reshape(2, 3)
    reach = np.array([x - lo[0], hi[0] - x, y - lo[1], hi[1] - y])
    if reach.max() - reach.min() > 0.02 * reach.max() + 0.05:
        return False  # its box is no square round the axis (a bar, a plate, a hex): not round, no boolean needed
    if prism is not None:
        area = prism.section.area()
        turned = prism.section.translate((-x, -y)).rotate(ROUND_TEST_DEG).translate((x, y))
        return bool(area > 0 and (prism.section ^ turned).area() >= (1 - ROUND_TOLERANCE) * area)
    volume = m.volume()
    if volume <= 0:
        return False
    turned = m.translate((-x, -y, 0.0)).rotate((0.0, 0.0, ROUND_TEST_DEG)).translate((x, y, 0.0))
    return bool((m ^ turned).volume() >= (1 - ROUND_TOLERANCE) * volume)


# Two prisms along their own z (plates, bars, gears, washers, rods, belts: read off their meshes) with
# parallel axes overlap by their sections' overlap times their overlap along the axis: 2-D booleans (Clipper2,
# in manifold3d), exact for prisms and some 50 times faster than the 3-D booleans of the meshes.
PRISM_TOLERANCE = 1e-3


@dataclass(frozen=True)
class _Prism:
    """A mesh that is a right prism along its frame's z: its section, grown section and extent along z."""

    section: Any
    grown: Any
    z: tuple[float, float]


def _prism(m: Any, search: float) -> _Prism | None:
    """``m`` as a prism (its section at mid-height, grown by ``search`` for the gap test), or None.

    A prism: its volume is its mid section's area times its height, and the sections just inside its two
    faces are the mid section (a counterbore, a flange, a chamfer or a pocket fail one of the two).
    """
    import manifold3d

    lo, hi = np.array(m.bounding_box()).reshape(2, 3)[:, 2]
    height = float(hi - lo)
    volume = m.volume()
    if height <= 0 or volume <= 0:
        return None
    mid = m.slice(float(lo + hi) / 2)
    area = mid.area()
    if area <= 0 or abs(volume - area * height) > PRISM_TOLERANCE * volume:
        return None
    for z in (lo + 0.02 * height, hi - 0.02 * height):
        cut = m.slice(float(z))
        if abs(cut.area() - area) > PRISM_TOLERANCE * area or (cut ^ mid).area() < (1 - PRISM_TOLERANCE) * area:
            return None
    # Grown 1 % past the search length: the round joins' chords lie inside the true offset.
    grown = mid.offset(search * 1.01, manifold3d.JoinType.Round, 2.0, 48)
    return _Prism(mid, grown, (float(lo), float(hi)))


def _prism_pair(pa: _Prism, pb: _Prism, rel: np.ndarray, fitted: bool, search: float
                ) -> tuple[float, float, float] | None:
    """``(volume, depth, gap)`` of two prisms as the 3-D branch measures them, or None for that branch.

    ``rel`` places b's frame in a's. None when the axes are not parallel. The gap of two parallel prisms is
    exact: across the layers' gap where their sections overlap, else the sections' distance and the layers'
    gap added as two legs of a right angle.
    """
    if abs(abs(rel[2, 2]) - 1.0) > 1e-9:
        return None
    zb = np.sort(rel[2, 3] + rel[2, 2] * np.asarray(pb.z))
    along = min(pa.z[1], zb[1]) - max(pa.z[0], zb[0])  # overlap along the axes; below 0: the gap between
    if along <= -search and not fitted:
        return 0.0, 0.0, search
    sb = pb.section.transform([[rel[0, 0], rel[0, 1], rel[0, 3]], [rel[1, 0], rel[1, 1], rel[1, 3]]])
    inter = None
    if along > 0:
        inter = pa.section ^ sb
        v = inter.area() * along
        if v > VOLUME_EPS_MM3:
            x0, y0, x1, y1 = inter.bounds()
            return v, float(min(x1 - x0, y1 - y0, along)), -math.inf
    if fitted:
        return 0.0, 0.0, math.inf  # a fit's gap is its clearance by design, not a near miss
    if (pa.grown ^ sb).is_empty():
        return 0.0, 0.0, search
    across = max(0.0, -along)
    if not (inter if inter is not None else pa.section ^ sb).is_empty():
        return 0.0, 0.0, min(across, search)  # overlapping sections (or touching ones in one layer)
    flat = _section_distance(pa.section, sb, search)
    return 0.0, 0.0, min(math.hypot(across, flat), search)


def _section_distance(a: Any, b: Any, search: float) -> float:
    """Distance between two disjoint cross sections, at most ``search``.

    Their nearest points are a vertex of one on an edge of the other; only vertices within ``search`` of the
    other's bounds and edges within ``search`` of the vertices' bounds can be nearer than ``search`` (the
    follower's and gears' contours have 1 000-2 400 edges, most far off).
    """
    contours = ([np.asarray(c, dtype=float) for c in a.to_polygons()],
                [np.asarray(c, dtype=float) for c in b.to_polygons()])
    bounds = (np.array(a.bounds()).reshape(2, 2), np.array(b.bounds()).reshape(2, 2))
    best = search
    for e in (0, 1):  # the edges of one, the vertices of the other
        q = np.concatenate(contours[1 - e])
        q = q[np.all((q >= bounds[e][0] - search) & (q <= bounds[e][1] + search), axis=1)]
        if not len(q):
            continue
        lo, hi = bounds[1 - e][0] - search, bounds[1 - e][1] + search
        for c in contours[e]:
            ends = np.roll(c, -1, axis=0)
            near = np.all((np.minimum(c, ends) <= hi) & (np.maximum(c, ends) >= lo), axis=1)
            if near.any():
                best = min(best, float(segments_distance(q, c[near], ends[near]).min()))
    return best


def _rings(sections: tuple[tuple[float, float, float], ...], length: float):  # noqa: ANN202
    """Rings round a shaft's round sections ``(x, y, r)``, in its frame, from z = 0, as one manifold."""
    import manifold3d

    out = None
    for x, y, r in sections:
        ring = (manifold3d.Manifold.cylinder(length, r + RING_OUTER_MM, circular_segments=96)
                - manifold3d.Manifold.cylinder(length, r + RING_INNER_MM, circular_segments=96))
        ring = ring.translate((float(x), float(y), 0.0))
        out = ring if out is None else out + ring
    return out


def _verify_rings(fit_list: list[Fit], inst: list[Instance], mans: list[Any], hits: dict[int, list[float]],
                  candidates: list, k: int, prism: Callable[[int], _Prism | None] | None = None
                  ) -> tuple[list[dict], list[dict]]:
    """Each fit's row, and the fits whose holder lacks material round the shaft at sampled angle ``k``.

    The share of a ring round the shaft that lies in the holder must be at least :data:`RING_MIN_SHARE` of
    the ring's cross-section times the holder's thickness where the shaft passes.
    """
    index = {i.id: n for n, i in enumerate(inst)}
    overlapping = {frozenset((inst[candidates[ci][0]].id, inst[candidates[ci][1]].id)) for ci in hits}
    rows, bad = [], []
    for f in fit_list:
        row: dict[str, Any] = {"a": f.a, "b": f.b, "kind": f.kind, "overlap": frozenset((f.a, f.b)) in overlapping}
        if f.ring and inst[index[f.a]].sections:
            sa, hb = inst[index[f.a]], inst[index[f.b]]
            share = None
            held = prism(index[f.b]) if prism is not None else None
            if held is not None:
                share = _ring_share(sa, hb, held, mans[index[f.a]], k)
            if share is None:
                share = _ring_share_3d(sa, hb, mans[index[f.a]], mans[index[f.b]], k)
            row["support"] = round(share, 3)
            if share < RING_MIN_SHARE:
                bad.append({"a": f.a, "b": f.b, "kind": f.kind, "support": round(share, 3)})
        rows.append(row)
    return rows, bad


def _ring_share(shaft: Instance, holder: Instance, held: _Prism, shaft_mesh: Any, k: int) -> float | None:
    """The holder's share of the rings round ``shaft`` at angle ``k`` by sections, or None (axes not parallel).

    The holder is a prism along the shaft: the share of the rings' volume in it is their sections' share.
    """
    import manifold3d

    rel = np.linalg.solve(shaft.matrices[k], holder.matrices[k])
    if abs(abs(rel[2, 2]) - 1.0) > 1e-9:
        return None
    lo, hi = np.array(shaft_mesh.bounding_box()).reshape(2, 3)[:, 2]
    zb = np.sort(rel[2, 3] + rel[2, 2] * np.asarray(held.z))
    if min(hi, zb[1]) - max(lo, zb[0]) <= 0:
        return 0.0
    rings = manifold3d.CrossSection()
    for x, y, r in shaft.sections:
        ring = (manifold3d.CrossSection.circle(r + RING_OUTER_MM, 96)
                - manifold3d.CrossSection.circle(r + RING_INNER_MM, 96)).translate((float(x), float(y)))
        rings = rings + ring
    section = held.section.transform([[rel[0, 0], rel[0, 1], rel[0, 3]], [rel[1, 0], rel[1, 1], rel[1, 3]]])
    return float((rings ^ section).area() / rings.area())


def _ring_share_3d(sa: Instance, hb: Instance, shaft_mesh: Any, holder_mesh: Any, k: int) -> float:
    """The holder's share of the rings round shaft ``sa`` at angle ``k``, by the meshes' boolean."""
    lo, hi = (np.array(shaft_mesh.bounding_box()).reshape(2, 3)[:, 2])
    ring = _rings(sa.sections, float(hi - lo)).translate((0.0, 0.0, float(lo)))
    hz = np.array(holder_mesh.bounding_box()).reshape(2, 3)[:, 2]
    # The holder's thickness where the shaft passes: all of it, or as far as a shaft that ends inside
    # it reaches (a rocker's pin 1 mm into the plate bonded on the rocker).
    m = sa.matrices[k]
    axis, s0 = m[:3, 2], float(m[:3, 3] @ m[:3, 2])
    held = np.asarray(holder_mesh.to_mesh().vert_properties, dtype=float)[:, :3]
    along = (held @ hb.matrices[k][:3, :3].T + hb.matrices[k][:3, 3]) @ axis
    reach = min(s0 + float(hi), float(along.max())) - max(s0 + float(lo), float(along.min()))
    thickness = max(min(float(hz[1] - hz[0]), reach), 1e-9)
    full = sum(math.pi * ((r + RING_OUTER_MM) ** 2 - (r + RING_INNER_MM) ** 2) for _, _, r in sa.sections)
    full *= thickness
    return float((ring.transform(sa.matrices[k][:3, :]) ^ holder_mesh.transform(hb.matrices[k][:3, :])).volume()) / full


def _rigid(a: Instance, b: Instance, idx: np.ndarray) -> bool:
    """True when ``b`` keeps one pose relative to ``a`` at all the angles ``idx``."""
    rel = np.linalg.solve(a.matrices[idx], b.matrices[idx])
    return bool(np.abs(rel - rel[0]).max() < 1e-9 * max(1.0, float(np.abs(rel[0]).max())))


def write_report(report: CollisionReport, out_dir: Path) -> list[Path]:
    """collision.json, collision.md and collision.png (smallest clearance over the crank angle)."""

    import matplotlib

    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt

    from cadgen.outdir import write_atomic
    from cadgen_base.jsonsafe import dumps as strict_json

    # Each file replaced atomically (a fresh temporary beside it, then rename): never written through a link.
    out_dir.mkdir(parents=True, exist_ok=True)
    js = out_dir / "collision.json"
    write_atomic(js, strict_json(report.to_dict(), indent=1) + "\n")
    png = out_dir / "collision.png"
    ang = 360.0 * np.arange(report.samples) / report.samples
    clr = np.array(report.clearance_by_angle)
    fig, ax = plt.subplots(figsize=(9, 3.5))
    shown = np.where(np.isfinite(clr), clr, np.nan)
    ax.plot(ang, shown, color="tab:blue")
    ax.axhline(0, color="red", lw=1)
    ax.set_xlabel("crank angle (deg)")
    ax.set_ylabel("smallest clearance (mm)\n(negative: overlap depth)")
    ax.set_title(f"{len(report.collisions)} colliding pairs, {len(report.too_close)} closer than "
                 f"{report.clearance_mm:g} mm, "
                 f"{report.samples} angles")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    write_atomic(png, buf.getvalue())
    md = out_dir / "collision.md"
    from collections import Counter

    kinds = Counter(f["kind"] for f in report.fits)
    lines = ["# Assembly check", "",
             f"{report.samples} crank angles, {report.parts} parts, {report.pairs_checked} pairs checked "
             f"(intended contacts included), {report.pairs_after_broad_phase} after the broad phase, "
             f"{report.time_s:.1f} s.", "",
             f"**{report.state}**; smallest clearance between parts in relative motion "
             f"{report.clearance_text}{_closest(report)} (asked: {report.clearance_mm:g} mm)"
             + ("." if report.closest_axial is None else
                f"; along a limb's normal, where an axle's or a pin's end stands proud in a layer gap, "
                f"{report.closest_axial['clearance_mm']:.2f} mm ({report.closest_axial['a']} / "
                f"{report.closest_axial['b']}; asked: {report.axial_clearance_mm:g} mm)."), "",
             f"Fits verified on the solids ({len(report.fits)}): "
             + ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) + ". Each is measured for overlap like "
             "any other pair; for shafts in laser-cut parts, the holder's material round the shaft is checked too.",
             "", "![clearance](collision.png)", ""]
    if report.collisions:
        lines += ["| part A | part B | fit | angles (deg) | max depth mm | max volume mm^3 |",
                  "|---|---|---|---|---|---|"]
        for c in report.collisions:
            lines.append(f"| {c.a} | {c.b} | {c.fit or '-'} | {_ranges(c.angles_deg, 360.0 / report.samples)} | "
                         f"{c.max_depth_mm:.2f} | {c.max_volume_mm3:.2f} |")
    if report.unsupported:
        lines += ["", "Fits whose holder has no material round the shaft (share of a ring round it):", ""]
        lines += [f"- {u['a']} in {u['b']} ({u['kind']}): {u['support']:.2f}" for u in report.unsupported]
    if report.unrealised:
        lines += ["", "Joints of the kinematic model with no physical feature:", ""]
        lines += [f"- {u['joint']} {u['parent']} -> {u['child']}: {u['why']}" for u in report.unrealised]
    if report.unheld:
        lines += ["", "Axles whose parts nothing holds together along them (a collar, a set screw or glue at each "
                  "end, spacers between):", ""]
        lines += [f"- {u['axle']}: {u['why']}" for u in report.unheld]
    if report.belts:
        lines += ["", "Belts that do not fit their path as placed:", ""]
        lines += [f"- {u['belt']}: {u['why']}" for u in report.belts]
    if report.tilting:
        lines += ["", f"Axles that could tilt: in no bushing long enough to hold them, and their bearings' outer "
                  f"faces less than {MIN_SUPPORT_SPAN_MM:g} mm apart:", ""]
        lines += [f"- {u['axle']}: {u['why']}" for u in report.tilting]
    if report.loose:
        lines += ["", f"Parts that no chain of contacts (a shaft in its hole, a pin, a bond, a clamp) holds to the "
                  f"stand ({STAND}):", ""]
        lines += [f"- {pid}" for pid in report.loose]
    if report.wobbly:
        lines += ["", f"Plates that never move but that the stand holds on one axis only (no tab in its slots, "
                  f"fewer than two fixed shafts through them on different axes): they could swing about it:", ""]
        lines += [f"- {pid}" for pid in report.wobbly]
    if report.untensioned:
        lines += ["", f"Belts with no tensioner (no room for an idler beside them; they fit their pulleys exactly "
                  f"and cannot be taken up): {', '.join(report.untensioned)}."]
    if report.too_close:
        lines += ["", f"Pairs in relative motion closer than the clearance ({report.clearance_mm:g} mm):", ""]
        for nm in report.too_close:
            lines.append(f"- {nm['a']} / {nm['b']}: {nm['min_gap_mm']:.2f} mm at "
                         f"{_ranges(nm['angles_deg'], 360.0 / report.samples)} deg")
    write_atomic(md, "\n".join(lines) + "\n")
    return [js, md, png]


def _closest(report: CollisionReport) -> str:
    """`` (A / B at 40 deg)`` for the pair with the smallest clearance, or nothing."""
    c = report.closest
    if c is None:
        return ""
    return f" ({c['a']} / {c['b']}, " + ("fixed to each other)" if c.get("fixed_relative") else
                                         f"at {c['angle_deg']:.0f} deg)")


def _ranges(angles: tuple[float, ...], step: float) -> str:
    """Angle list as ranges: 0-35, 90-120."""
    if not angles:
        return ""
    out = []
    start = prev = angles[0]
    for a in angles[1:]:
        if a - prev > step * 1.5:
            out.append(f"{start:.0f}-{prev:.0f}" if prev != start else f"{start:.0f}")
            start = a
        prev = a
    out.append(f"{start:.0f}-{prev:.0f}" if prev != start else f"{start:.0f}")
    return ", ".join(out)
