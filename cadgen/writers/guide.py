"""``guide.html``: the assembly guide, in build order, with a picture per step and the shopping list.

The steps come from the mechanism and the placed parts, never from a list written per example: the frame
and stand first, then each limb from its root module outward (the axles and pulleys between the frame's
plates, then the gears and linkage outside them), then the crank shaft with the drive belts, and last the
handle with the timing. Every part of the assembly (and every stock part the model buys without a solid,
such as collars) is in exactly one step; :func:`assembly_steps` raises if one is left over.

Each step's picture shows the parts it adds in colour on what is already built (light grey), parts stacked
along a limb's axles pulled apart along them (an exploded view); the layer order along every axle is read
off the solids (their vertices projected on the axle), the checks off the kinematic model (how far each
link swings over one turn). The page is one self-contained file (pictures as data URIs, no scripts or
styles fetched), rendered with Jinja2 and printable to PDF from any browser.
"""

from __future__ import annotations

import base64
import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cadgen.writers.dxf import short_label
from cadgen_base.errors import CadgenError
from parts_catalog import GT2_PITCH_MM, load_catalog
from solver.mechanism import Belt, Idler, Mechanism, SpurGear, StockPart, TieRod

# Fit kinds (cadgen.collide.Fit) in a maker's words.
_FIT_WORDS = {
    "keyed": "keyed (D-flat on the shaft's flat)", "free": "turns free", "bearing": "bearing hole",
    "set_screw": "set screw tightened on the shaft", "bevel": "mitre gears", "frame": "rod passes through",
}
_FRAME_KINDS = ("body_plate", "bearing_plate", "tie_rod", "washer", "hex_nut")
GREY = (0.9, 0.9, 0.9)  # parts built in earlier steps
EXPLODE = 1.0  # an exploded layer moves this many times its height above the body plate, along the axle


@dataclass(frozen=True)
class Layer:
    """One part on a shaft: where along it (mm from the shaft's first end) and how it is held."""

    part: str
    label: str
    start_mm: float
    end_mm: float
    fit: str
    step: int
    holds: bool = False  # it holds its place on the shaft by itself (a collar, a set screw, glue)


@dataclass(frozen=True)
class Stack:
    """The parts along one shaft (axle, crank shaft or tie rod), in order from its first end."""

    shaft: str
    label: str
    length_mm: float
    layers: tuple[Layer, ...]

    @property
    def face_to_face(self) -> list[tuple[str, str]]:
        """Labels of neighbouring layers with no gap between them (plates clamped together on a tie rod)."""
        return [(a.label, b.label) for a, b in zip(self.layers, self.layers[1:]) if b.start_mm - a.end_mm < 0.5]

    @property
    def held_by(self) -> list[str]:
        """Labels of the layers that hold their place on the shaft by themselves (set screws, glue): what keeps
        the stack together along it."""
        return [la.label for la in self.layers if la.holds]


@dataclass(frozen=True)
class Step:
    """One assembly step.

    Attributes:
        number: 1-based.
        title: Short heading.
        text: What to do, in a sentence or three.
        parts: Ids of the parts this step adds (placed parts, then stock parts without a solid).
        checks: What to check before going on.
        explode: Pull its parts apart along its limb's axles in the picture.
        limb: The limb it builds (None for the frame, stand and crank).
        focus: The parts its picture is framed on (empty: the whole figure).
    """

    number: int
    title: str
    text: str
    parts: tuple[str, ...]
    checks: tuple[str, ...]
    explode: bool = False
    limb: str | None = None
    focus: tuple[str, ...] = ()


def assembly_steps(mech: Mechanism, instances: list) -> tuple[Step, ...]:
    """The build order: frame, stand, each limb root module first, crank and belts, handle and timing.

    Raises:
        CadgenError: A part fits no step (a new kind of part the guide does not know yet).
    """
    from solver.kinematics import simulate

    poses = simulate(mech, 2 * math.pi * np.arange(72) / 72)
    ids = [i.id for i in instances]
    by_id = {i.id: i for i in instances}
    unplaced = [p for p in mech.parts_of(StockPart) if p.id not in by_id]
    taken: set[str] = set()
    steps: list[Step] = []

    def add(title: str, text: str, parts: list[str], checks: list[str], explode: bool = False,
            limb: str | None = None, focus: tuple[str, ...] = ()) -> None:
        parts = [p for p in parts if p not in taken]
        if not parts:
            return
        # A stock part without a solid (collars) goes with the shaft it sits on.
        extra = [p.id for p in unplaced if p.id not in taken and getattr(p, "axle", None) in parts]
        taken.update(parts + extra)
        if limb is not None and not focus:
            # A limb's step is framed on what it adds (its shafts reach across the frame: left out of the box).
            focus = tuple(p for p in parts if p in by_id and by_id[p].kind != "axle") or tuple(parts)
        checks = checks + [_belt_check(mech, b) for b in belts if b.id in parts]
        steps.append(Step(len(steps) + 1, title, text, tuple(parts + extra), tuple(checks), explode, limb, focus))

    belts = list(mech.parts_of(Belt))
    # A horizontal body plate's posts stand in the base: they go in with the stand, the plate on them.
    posts = [r.id for r in mech.parts_of(TieRod) if r.plates and r.plates[-1] == "frame/base"]
    on_posts = posts + [f"{r}/{k}" for r in posts for k in ("washers", "nuts")]
    # From the base up: a limb's mitre bracket, then its body plate (a post lists its plates from the top).
    post_plates = list(dict.fromkeys(q for r in mech.parts_of(TieRod) if r.id in posts for q in r.plates[-2::-1]))
    frame = [i for i in ids if by_id[i].kind in _FRAME_KINDS and i not in on_posts and i not in post_plates]
    plates = {i.limb: i for i in instances if i.kind == "body_plate"}
    # The bearing plates (on the tie rods, on a foot of their own or on a limb's posts); a mitre bracket holds
    # its output axle.
    bearings = {i.limb: i for i in instances if i.kind == "bearing_plate" and i.id.endswith("/bearing_plate")}
    brackets = [i.id for i in instances if i.kind == "bearing_plate" and i.id.endswith("/mitre_bracket")]
    checks = [f"{short_label(b)}: the output gear's hub against the spacer washer on one face, the collar pushed "
              "against the other face and its set screw tight: the output axle turns freely with no end play."
              for b in brackets]
    for limb, b in bearings.items():
        body = plates.get(limb)
        if body is not None and body.z_range and b.z_range:
            gap = min(abs(body.z_range[0] - b.z_range[1]), abs(b.z_range[0] - body.z_range[1]))
            checks.append(f"{short_label(body.id)} and {short_label(b.id)} are {gap:.1f} mm apart (inner faces), "
                          "parallel" + (", on every tie rod." if mech.part(b.id).crank is not False else
                                        ": the axles through both turn freely."))
    rods = [i for i in frame if by_id[i].kind == "tie_rod"]
    text = ("Cut the tie rods to the lengths of `cutlist.csv`. Thread each body plate"
            + (" and its bearing plate" if bearings else "") + " onto the rods with a washer and a nut on both "
            "faces of every plate, at the positions of the layer list below; tighten the nuts against each "
            "other so the plates stand square to the rods." if rods else
            "Lay out the body plates: they carry the limbs' axles and the crank shaft.")
    # A coronal arm's bearing plate (and its mitre bracket) stands on a foot of its own, off the rods.
    standing = [b.id for b in bearings.values() if mech.part(b.id).crank is False and b.id not in post_plates]
    if standing:
        text += (f" {', '.join(short_label(b) for b in standing)} stand on the base on feet of their own (the "
                 "next step), parallel to their arms' body plates, which they second as bearings: set them "
                 "where the layer list puts them along their axles.")
        braces = [r.id for r in mech.parts_of(TieRod) if "_brace_" in r.id]
        if braces:
            text += (f" Tie each to its body plate with its two brace rods ({', '.join(short_label(r) for r in braces)}"
                     "), a washer and a nut on both faces of both plates, the plates' inner faces the layer "
                     "list's distance apart.")
    add("Frame", text, frame, checks + ["Every plate is square to the rods; nothing wobbles when you press on it."])
    base = [i for i in ids if by_id[i].kind in ("base_plate", "rubber_foot")]
    pads = any(by_id[i].kind == "rubber_foot" for i in base)
    add("Stand", "Push the feet's tabs on the lower edges of the frame plates into the base's slots until they "
        "sit home, and glue them." + (" Stick the rubber feet under the base's four corners." if pads else ""),
        base, ["The tabs are flush with the underside of the base; the figure stands on a table without rocking"
               + (" (on its rubber feet, the posts' lower nuts clear of the table)." if pads else ".")])
    if posts:
        names = ", ".join(short_label(p) for p in post_plates)
        add("Posts", "Cut the posts (threaded rod) to the lengths of `cutlist.csv`. Stand each in its hole in the "
            "base with a washer and a nut on both faces of the base, then set " + names + " on the posts, in "
            "that order from the base up, with a washer and a nut on both faces of each, at the heights of the "
            "layer list (a mitre bracket's hole takes its output axle); level each before you tighten.",
            [i for i in on_posts + post_plates if i in by_id],
            [f"{names}: each level and square to its posts; none rocks when you press on its edge."])
    for limb in mech.limbs:
        name = limb.name
        root_drive = f"{name}/{limb.modules[0]}/D" if limb.modules else None
        for module in limb.modules:
            mine = [i for i in ids if by_id[i].limb == name and by_id[i].group == module and i not in taken]
            pulleys = [i for i in mine if by_id[i].kind in ("pulley", "belt")]
            shafts = {by_id[i].axle for i in pulleys if by_id[i].axle}
            inner = [i for i in mine if i in pulleys or i in shafts]
            inner += [t for b in pulleys for t in tensioner(mech, b) if t in by_id and t not in inner]
            lab = short_label(f"{name}/{module}/x")[:-1]
            if inner:
                add(f"{_title(name)}, module {module}: axles and pulleys",
                    "Slide each axle through its bearing holes, threading its pulleys (and belts) on between "
                    "the plates in the order of the layer list, a spacer washer or sleeve wherever the list "
                    "has one; leave the pulleys' set screws loose for the timing." + _idler_text(mech, inner), inner,
                    ["Every axle turns freely by hand in its holes.",
                     "Each belt sits on the teeth of both its pulleys, centred on them."], limb=name)
            rest = [i for i in mine if i not in taken]
            swing = _swing(mech, poses, name, module)
            turn = "" if root_drive is None else _turns(poses, root_drive)
            add(f"{_title(name)}, module {module}: gears and linkage",
                f"Fit the gears, bars and link plate of {lab.strip()} in the layer order below (D-holes on "
                "the D-flats; pins through the bars' ends, glued only where the parts list says so), the mesh "
                "marks of every gear pair facing each other, with the spacer washers and sleeves where the list "
                "has them. Push each collar against its stack and tighten its set screw, press each retaining "
                "washer on against its stack (the one on the crank's pin against the coupler, so it turns free "
                "without end play); where the list says a part is glued on its shaft's end (no room "
                "for a stop), glue it once the timing is set."
                + _cam_note(mech, name, module) + _glued_note(mech, rest), rest,
                ([f"Turn gear {short_label(root_drive)} {turn}: {swing}"] if swing and root_drive else []) +
                ["Nothing rubs: the bars pass each other, the gears mesh without binding."],
                explode=True, limb=name)
        rest = [i for i in ids if by_id[i].limb == name and i not in taken and by_id[i].group != "drive"]
        if rest:
            add(f"{_title(name)}: remaining parts", "Fit the remaining parts of this limb as the layer list shows.",
                rest, [], explode=True, limb=name)
    crank = [i for i in ids if i not in taken and by_id[i].kind != "crank_handle"
             and (i == "crank/shaft" or by_id[i].group in ("drive", "crank"))]
    add("Crank shaft and drive belts",
        "Slide the crank shaft through the frame's plates, threading each limb's crank pulley on with its drive "
        "belt over it and over the limb's first pulley" + _shaft_collars(mech) + ". Leave the pulleys' set screws loose."
        + _idler_text(mech, crank),
        crank, ["The shaft turns freely in every plate.",
                "Every drive belt runs straight, on the teeth of both its pulleys."])
    handle = [i for i in ids if i not in taken and by_id[i].kind == "crank_handle"]
    roots = [f"{short_label(f'{lm.name}/{m}/D')}" for lm in mech.limbs for m in lm.modules]
    # cadgen.cad engraves an index mark on the body plate beside each gear D that turns on a body axle.
    from cadgen.cad import body_axle_drives

    indexed = sum(len(body_axle_drives(mech, lm)) for lm in mech.limbs)
    where = ("at the index mark engraved on the body plate just outside its teeth" if indexed == len(roots) else
             "at the index mark engraved on the body plate beside it where there is one")
    add("Handle and timing",
        "Fix the handle on the crank shaft and turn it to point forward (crank angle 0). With every pulley's set "
        f"screw loose, turn each module's gear D until its engraved arrow points straight up, {where}, "
        "the root module "
        f"of each limb first ({', '.join(roots)}), and tighten the set screws of the pulleys on its axles; "
        "re-check that every gear pair meshes on its plain marks. Then turn the crank slowly through a full turn.",
        handle, focus=tuple(handle), checks=["Every limb moves as `viewer.html` shows at the same crank angle.",
                                             "One full turn of the crank needs no force beyond a light even pull; nothing knocks."])
    left = [i for i in ids if i not in taken] + [p.id for p in unplaced if p.id not in taken]
    if left:
        raise CadgenError(f"the assembly guide has no step for {len(left)} parts: {', '.join(left[:5])}")
    return tuple(steps)


def _cam_note(mech: Mechanism, limb: str, module: str) -> str:
    """The cam module's own assembly, where the module is one (:class:`~solver.mechanism.Cam`)."""
    from solver.mechanism import Cam

    cam = next((j for j in mech.joints_of(Cam) if j.parent.startswith(f"{limb}/{module}/")), None)
    if cam is None:
        return ""
    back, ring = (short_label(f"{limb}/{module}/{x}") for x in ("cam_back", "cam_ring"))
    gd, ga = (mech.get_part(f"{limb}/{module}/{x}") for x in ("D", "A"))
    reduced = ""
    if isinstance(gd, SpurGear) and isinstance(ga, SpurGear) and gd.teeth != ga.teeth:
        reduced = (f" Its gear A ({ga.teeth} teeth) is larger than gear D ({gd.teeth}): D turns "
                   f"{ga.teeth / gd.teeth:g} times for one turn of the track; mind which is which.")
    return (f" This module is a cam.{reduced} Press the roller's pin into {short_label(cam.child)} from below and "
            f"slide the ball bearing {short_label(cam.roller)} on it; fit {short_label(cam.child)} on its axle with its mesh "
            f"marks on the knee gear's. Then the track, from the gears up: {short_label(cam.parent)} (the inner "
            f"cam) on gear A's axle with its D-hole on the flat, so that the roller sits against its edge; "
            f"{ring} round it, the roller in the groove between them; {back} on top, its D-hole on the flat, "
            f"and the two pins through {back} into {ring}. Turn the crank slowly by hand: the roller must run "
            "all the way round the groove without binding before you glue the inner cam to the back disc.")


def _glued_note(mech: Mechanism, parts: list[str]) -> str:
    """`` Glue: LL m1B.`` for the step's parts glued on their shafts, or nothing."""
    glued = [short_label(p) for p in parts if (q := mech.get_part(p)) is not None and q.glued]
    return f" Glued on their shafts: {', '.join(glued)}." if glued else ""


def tensioner(mech: Mechanism, belt: str) -> list[str]:
    """The parts of a belt's tensioner: its idler, the stud, and the sleeve, washers and nuts on the stud."""
    idler = next((q for q in mech.parts_of(Idler) if q.belt == belt), None)
    if idler is None:
        return []
    stud = idler.axle
    return [idler.id, stud] + [q.id for q in mech.parts if q.id != idler.id and (
        q.axle == stud and q.id != stud or getattr(q, "rod", None) == stud)]


def _shaft_collars(mech: Mechanism) -> str:
    """Where the crank shaft's collars go (nothing when it has none)."""
    from solver.mechanism import Collar

    mine = [q for q in mech.parts_of(Collar) if q.axle == "crank/shaft" and q.limb]
    if not mine:
        return " (nothing holds the shaft along its axis: the catalogue has no collar of its bore)"
    plates = sorted({short_label(f"{q.limb}/body_plate") for q in mine})
    return (f", and its collars {', '.join(short_label(q.id) for q in mine)} on both faces of {', '.join(plates)}: "
            "push them against the plate and tighten their set screws so the shaft turns without end play")


def _idler_text(mech: Mechanism, parts: list[str]) -> str:
    """How to mount the idlers among ``parts`` (nothing when there are none)."""
    idlers = [q for q in mech.parts_of(Idler) if q.id in parts]
    if not idlers:
        return ""
    labels = ", ".join(short_label(q.id) for q in idlers)
    return (f" Each belt's idler ({labels}) goes on its stud inside the belt's loop: the stud through the slot of the "
            "body plate with a washer and nut on the outer face, and below the plate a washer, the sleeve, a washer, "
            "the idler, a washer and a nut (the layer list has the heights). With the nut finger-tight and the stud "
            "at the slot's inner end, put the belt on round its pulleys and the idler, slide the stud outward along "
            "the slot until the belt is taut, and tighten both nuts.")


def _belt_check(mech: Mechanism, belt: Belt) -> str:
    """What to feel for when a belt is on: its tension (with an idler, the slot's range), or its designed slack."""
    idler = next((q for q in mech.parts_of(Idler) if q.belt == belt.id), None)
    if idler is not None:
        (x0, y0), (x1, y1) = idler.slot_mm
        slot = math.hypot(x1 - x0, y1 - y0)
        loose, tight = idler.travel_mm
        return (f"Belt {short_label(belt.id)} ({belt.catalog_id}) is tensioned by idler {short_label(idler.id)}: its "
                f"{slot:.1f} mm slot runs from {-loose:.1f} mm of slack (stud at the inner end, to fit the belt) to "
                f"{tight:.1f} mm of take-up (outer end); the belt is at its length {_along(idler):.0f}% of the way "
                f"out. Taut, a span pressed midway gives 1-2 mm and the belt does not jump a tooth when you hold "
                f"one pulley and turn the other.")
    slack = float(belt.slack_teeth or 0.0)
    return (f"Belt {short_label(belt.id)} ({belt.catalog_id}) has {slack:.2f} teeth ({slack * GT2_PITCH_MM:.1f} mm) "
            "of slack by design: it goes on by hand without forcing and does not jump a tooth when you hold one "
            "pulley and turn the other. (It has no tensioner: there was no room for an idler beside it.)")


def _along(idler: Idler) -> float:
    """Where along its slot (percent, from the loose end) an idler sits with the belt at its pitch length."""
    a, b = (np.asarray(e, dtype=float) for e in idler.slot_mm)
    ab = b - a
    return 100.0 * float((np.asarray(idler.position_mm) - a) @ ab) / max(float(ab @ ab), 1e-12)


def _title(limb: str) -> str:
    return limb.replace("_", " ").capitalize()


def _turns(poses: Any, gear: str) -> str:
    """How many turns gear ``gear`` makes per crank turn, in words."""
    a = np.unwrap(poses.part_angle[gear])
    n = len(a)
    turns = abs(float(a[-1] - a[0])) * n / (n - 1) / (2 * math.pi)
    half = round(turns * 2) / 2
    return "one full turn" if half == 1 else f"{half:g} turns (one crank turn)"


def _swing(mech: Mechanism, poses: Any, limb: str, module: str) -> str:
    """How far the link a module moves swings over one crank turn, relative to the link it hangs from."""
    idx = int(module[1:]) if module[1:].isdigit() else None
    if idx is None:
        return ""
    link, parent = f"{limb}/l{idx}", "body" if idx == 1 else f"{limb}/l{idx - 1}"
    if link not in poses.link_angle or parent not in poses.link_angle:
        return ""
    rel = np.degrees(np.unwrap(poses.link_angle[link] - poses.link_angle[parent]))
    return (f"{short_label(link + '/plate')} swings {rel.max() - rel.min():.0f} deg relative to "
            f"{'the frame' if idx == 1 else short_label(parent + '/plate')}, smoothly and back.")


def placed_points(instances: list, manifolds: list, pose: int) -> dict[str, np.ndarray]:
    """Every part's mesh vertices in body axes at sampled pose ``pose``."""
    from cadgen.render import assembly_meshes

    return {inst.id: mesh.vertices for inst, mesh in zip(instances, assembly_meshes(instances, manifolds, pose))}


def stacks(mech: Mechanism, instances: list, points: dict[str, np.ndarray], steps: tuple[Step, ...],
           catalog: str | None = None) -> dict[str, Stack]:
    """The layer order along every shaft, read off the placed solids (``catalog``: the design's catalogue
    folder, which says which stops are push-on retainers rather than collars)."""
    from cadgen.collide import fits, holds_on_axle
    from parts_catalog import load_catalog

    cat = load_catalog(catalog)

    step_of = {p: s.number for s in steps for p in s.parts}
    by_kind = {i.id: i.kind for i in instances}
    members: dict[str, list[tuple[str, str]]] = {}
    for f in fits(mech, instances):
        if f.kind in _FIT_WORDS:
            members.setdefault(f.a, []).append((f.b, _FIT_WORDS[f.kind]))
    out = {}
    for shaft, parts in members.items():
        pts = points.get(shaft)
        if pts is None or len(pts) < 2:
            continue
        centre = pts.mean(axis=0)
        axis = np.linalg.svd(pts - centre, full_matrices=False)[2][0]  # a shaft is long and thin
        s = (pts - centre) @ axis
        lo, length = float(s.min()), float(s.max() - s.min())
        layers = []
        for pid, fit in parts:
            q = points.get(pid)
            if q is None or by_kind.get(pid) in ("washer", "hex_nut"):  # a rod's washers and nuts: one solid each
                continue
            t = (q - centre) @ axis - lo
            start, end = (round(float(x), 1) + 0.0 for x in (t.min(), t.max()))  # + 0.0: no "-0.0"
            part = mech.get_part(pid)
            held = fit + ", glued on the shaft's end" if part is not None and part.glued else fit
            if getattr(part, "catalog_id", None) and getattr(cat.get(part.catalog_id), "kind", "") == "push_on_retainer":
                held = "pushed on hard against the stack (a retaining washer: its teeth grip the shaft)"
            layers.append(Layer(pid, short_label(pid), start, end, held, step_of.get(pid, 0),
                                part is not None and holds_on_axle(part)))
        layers.sort(key=lambda layer: (layer.start_mm, layer.end_mm))
        out[shaft] = Stack(shaft, short_label(shaft), length, tuple(layers))
    return out


@dataclass(frozen=True)
class Scene:
    """What one step's picture draws: meshes (the step's parts first), how many are the step's, the view."""

    meshes: tuple[Any, ...]
    new: int
    azimuth_deg: float
    view_points: np.ndarray


def step_scenes(mech: Mechanism, instances: list, manifolds: list, steps: tuple[Step, ...], pose: int
                ) -> list[Scene]:
    """Per step: its parts in colour (pulled apart along the axles where it explodes), earlier parts faint
    grey, later parts left out; framed on the step's focus (the parts a limb's step adds), else the figure."""
    from cadgen.render import assembly_meshes

    meshes = dict(zip([i.id for i in instances], assembly_meshes(instances, manifolds, pose)))
    by_id = {i.id: i for i in instances}
    frame = np.concatenate([m.vertices for m in meshes.values()])
    normals = {lm.name: np.asarray(lm.normal, dtype=float) for lm in mech.limbs}
    plates = {i.limb: i.z_range for i in instances if i.kind == "body_plate" and i.z_range}
    done: set[str] = set()
    out = []
    for st in steps:
        focus = [meshes[p].vertices for p in st.focus if p in meshes]
        view = [_padded(np.concatenate(focus), least=0.35 * np.ptp(frame, axis=0).max())] if focus else [frame]
        new, old = [], []
        for pid, mesh in meshes.items():
            if pid in done:
                old.append(dataclasses.replace(mesh, color=GREY, faint=True))
            elif pid in st.parts:
                v = mesh.vertices
                inst = by_id[pid]
                if st.explode and inst.limb in normals and inst.z_range and inst.kind != "axle":
                    top = plates.get(inst.limb, (0.0, 0.0))[1]
                    shift = EXPLODE * max(0.5 * (inst.z_range[0] + inst.z_range[1]) - top, 0.0)
                    v = v + shift * normals[inst.limb]
                    view.append(v)
                new.append(dataclasses.replace(mesh, vertices=v))
        # Look from the side the focus is on (a left limb from the figure's left), else from front right.
        side = np.concatenate(focus).mean(axis=0)[1] - frame.mean(axis=0)[1] if focus else -1.0
        az = 50.0 if side > 0 else -50.0
        out.append(Scene(tuple(new + old), len(new), az, np.concatenate(view)))
        done.update(st.parts)
    return out


def step_pictures(mech: Mechanism, instances: list, manifolds: list, steps: tuple[Step, ...], pose: int,
                  width: int = 640, height: int = 430) -> list[bytes]:
    """One PNG per step (:func:`step_scenes`)."""
    from cadgen.render import render_png

    return [render_png(list(sc.meshes), io.BytesIO(), width, height, azimuth_deg=sc.azimuth_deg,
                       view_points=sc.view_points).getvalue()
            for sc in step_scenes(mech, instances, manifolds, steps, pose)]


def _padded(points: np.ndarray, factor: float = 1.2, least: float = 0.0) -> np.ndarray:
    """The corners of the points' box grown by ``factor`` about its centre, at least ``least`` across (some
    context round a close-up: a small part is shown with what it sits on)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    c, h = (lo + hi) / 2, np.maximum((hi - lo) / 2 * factor, least / 2)
    return np.array([[c[0] + sx * h[0], c[1] + sy * h[1], c[2] + sz * h[2]]
                     for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


def write_guide(path: Path, mech: Mechanism, steps: tuple[Step, ...], pictures: list[bytes],
                shafts: dict[str, Stack], rows: list[dict[str, Any]], cuts: list[dict[str, Any]],
                sheets: int, notes: dict[str, str], cover: bytes | None = None,
                kinds: dict[str, str] | None = None, catalog: Path | None = None) -> None:
    """Render ``guide.html`` (one self-contained file).

    Args:
        path: The file to write.
        mech: The mechanism as built (its frame included).
        steps: :func:`assembly_steps`; ``pictures`` one PNG per step (:func:`step_pictures`).
        shafts: :func:`stacks`, by shaft id.
        rows: The BOM rows (``bom.csv``), for what to buy and the parts' labels and files.
        cuts: The rows of ``cutlist.csv``.
        sheets: How many laser sheets.
        notes: The laser notes every DXF carries (:func:`cadgen.writers.dxf.fabrication_notes`).
        cover: A PNG of the finished figure.
        kinds: Part kinds by id (the placed instances'), for the parts lists.
        catalog: The catalogue folder the parts came from (default: the shipped one).
    """
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    from cadgen.writers.bom import total_cost

    env = Environment(loader=PackageLoader("cadgen", "templates"), autoescape=select_autoescape(["html", "j2"]),
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    by_item = {r["item"]: r for r in rows}
    cut_of = {c["cut"]: c for c in cuts}
    stock = {p.id: p for p in mech.parts_of(StockPart)}
    views = []
    for st, png in zip(steps, pictures):
        parts: list[dict[str, str]] = []
        bought: dict[str, dict[str, str]] = {}  # bought parts of one catalogue id: one row, its count
        for pid in st.parts:
            line = _part_line(pid, stock.get(pid), by_item, cut_of, (kinds or {}).get(pid))
            if line["label"] or pid not in stock or not stock[pid].catalog_id:
                parts.append(line)
                continue
            cid = stock[pid].catalog_id
            if cid in bought:
                row = bought[cid]
                row["qty"] = str(int(row["qty"]) + int(line["qty"]))
                row["part"] = row["part"].split(" (+")[0] + f" (+{int(row['qty']) - int(row['first'])} more)"
            else:
                bought[cid] = {**line, "first": line["qty"]}
                parts.append(bought[cid])
        views.append({"step": st, "img": _data_uri(png), "parts": parts,
                      "stacks": [shafts[p] for p in st.parts if p in shafts]})
    eur, unpriced = total_cost(rows)
    html = env.get_template("guide.html.j2").render(
        name=mech.name, steps=views, cover=None if cover is None else _data_uri(cover),
        buy=[r for r in rows if r["source"] == "catalog"], laser=[r for r in rows if r["source"] == "laser"],
        cuts=cuts, sheets=sheets, total=eur, unpriced=unpriced, notes=notes, tools=tools(rows, load_catalog(catalog)),
        thickness=mech.sheet.thickness_mm, material=mech.sheet.material.replace("_", " "))
    Path(path).write_text(html, encoding="utf-8")


def _part_line(pid: str, stock: Any, by_item: dict[str, dict], cut_of: dict[str, dict],
               kind: str | None = None) -> dict[str, str]:
    """One row of a step's parts table: label, part, what it is, where it comes from."""
    if pid in by_item:  # a laser part (its own BOM row)
        r = by_item[pid]
        return {"label": r["label"], "part": pid, "what": (kind or r["kind"]).replace("_", " "), "qty": "1",
                "source": r["note"]}
    if pid in cut_of:
        c = cut_of[pid]
        bushing = getattr(stock, "in_plate", None)
        through = " and ".join(getattr(stock, "through", None) or ())
        what = (f"bushing cut (glue it through {through} into {bushing}'s hole, the two bonded: one laminate)"
                if bushing and through else
                f"bushing cut (glue it into {bushing}'s hole, flush with the face its axle's stack is on)"
                if bushing else "spacer sleeve cut" if c["profile"] == "tube"
                else f"{c['profile'].replace('_', '-')} rod cut")
        return {"label": short_label(pid), "part": pid, "what": what,
                "qty": "1", "source": f"{c['length_mm']:g} mm from rod {c['rod']} ({c['stock_id']}, cutlist.csv)"}
    if stock is not None and stock.catalog_id:
        r = by_item.get(stock.catalog_id, {})
        held = getattr(stock, "in_plate", None)  # a ball bearing as an axle's bushing
        return {"label": "", "part": pid, "what": (r.get("note") or stock.kind.replace("_", " "))
                + (f"; glue it into {held}'s hole, its faces where the layer list puts them" if held else ""),
                "qty": f"{int(stock.quantity)}", "source": stock.catalog_id}
    return {"label": short_label(pid), "part": pid, "what": (stock.kind if stock else "part").replace("_", " "),
            "qty": "1", "source": "made by cadgen"}


# ISO 4026 set screws: hex key across flats; ISO 4032 nuts: spanner across flats (mm), by thread diameter.
_HEX_KEY_MM = {3: 1.5, 4: 2.0, 5: 2.5, 6: 3.0, 8: 4.0}
_SPANNER_MM = {3: 5.5, 4: 7.0, 5: 8.0, 6: 10.0, 8: 13.0}


def tools(rows: list[dict[str, Any]], catalog: Any) -> list[str]:
    """The tools the bought parts need, from the BOM rows: hex keys for the set screws, spanners for the nuts.

    A collar names its set screw in the catalogue; a stock GT2 pulley's grub screw is M3 up to a 1/4 inch
    bore and M4 above (the common convention; check your supplier's).
    """
    screws: set[int] = set()
    nuts: set[int] = set()
    kinds = {r["kind"] for r in rows}
    for r in rows:
        if r["source"] != "catalog":
            continue
        rec = catalog.get(r["catalog_id"])
        if r["kind"] == "collar" and getattr(rec, "set_screw", ""):
            screws.add(int(float(rec.set_screw.lstrip("Mm"))))
        elif r["kind"] == "pulley":
            screws.add(3 if rec.bore_mm <= 6.35 else 4)
        elif r["kind"] == "hex_nut":
            nuts.add(round(rec.diameter_mm))
    out = [f"hex key {_HEX_KEY_MM.get(d, d / 2):g} mm for the M{d} set screws" for d in sorted(screws)]
    out += [f"spanner {_SPANNER_MM.get(d, 1.75 * d):g} mm (two, to lock nuts against each other) for the M{d} nuts"
            for d in sorted(nuts)]
    if "rod" in kinds:
        out.append("a hacksaw, a file and a vice for the rod cuts (run a nut off a threaded rod's cut end to "
                   "clean its thread)")
    if "pin" in kinds or "plate" in kinds:
        out.append("wood glue (the base's tabs, the glued pins)")
    return out


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")
