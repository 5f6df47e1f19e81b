"""Reading a mechanism.json (from ``cadgen solve``, or written by hand) strictly.

The document is checked against ``cadgen/schemas/mechanism.schema.json``
(types, finite numbers within bounds, id patterns, kinds), then every
reference in it is resolved (axles, carriers, joint ends, couplers, belts,
pulleys, limbs), so the CAD layer only ever sees a well-formed mechanism.
Kinematic problems (a four-bar that cannot close) are found by
:func:`solver.kinematics.simulate` and reported as errors too. The result is
the typed :class:`solver.mechanism.Mechanism`.
"""

from __future__ import annotations

import itertools
import json
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema

from cadgen.inputs import check_name, field_path, load_json_file, snippet, strict_validator
from cadgen_base.errors import MechanismError
from solver.mechanism import (
    Axle,
    Belt,
    BeltDrive,
    BevelPair,
    Cam,
    CamPlate,
    Collar,
    CouplerBar,
    Follower,
    FourBar,
    Idler,
    LinkPlate,
    Mechanism,
    Mesh,
    Part,
    Pin,
    Pulley,
    RodFitting,
    Roller,
    SpurGear,
    Stud,
    TieRod,
)

MAX_MECHANISM_BYTES = 16 << 20  # the examples' are 55-70 KB


@lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The mechanism document's JSON Schema."""
    return json.loads(resources.files("cadgen").joinpath("schemas/mechanism.schema.json").read_text())


@lru_cache(maxsize=1)
def _validators() -> tuple[jsonschema.Draft202012Validator, dict[str, jsonschema.Draft202012Validator]]:
    """The document's validator with each part checked for its kind alone, and one validator per kind.

    The schema gives each kind's part its own schema by an if/then on ``kind``; tried in turn, the 25 of them
    were most of a mechanism's validation (1-2 s for the walker's 349 parts). A part is checked against its own
    kind's schema instead, read from those if/then: the same rules.
    """
    s = schema()
    items = s["properties"]["parts"]["items"]
    by_kind = {b["if"]["properties"]["kind"]["const"]: strict_validator({**b["then"], "$defs": s["$defs"]})
               for b in items["allOf"]}
    top = {**s, "properties": {**s["properties"], "parts": {
        **s["properties"]["parts"], "items": {k: v for k, v in items.items() if k != "allOf"}}}}
    return strict_validator(top), by_kind


def _schema_errors(doc: dict[str, Any], most: int = 200) -> list[Any]:
    """Up to ``most`` of the document's schema errors: the document's, then each part's against its kind's."""
    top, by_kind = _validators()
    errors = list(itertools.islice(top.iter_errors(doc), most))
    parts = doc.get("parts")
    for i, part in enumerate(parts if isinstance(parts, list) else ()):
        kind = part.get("kind") if isinstance(part, dict) else None
        if len(errors) >= most or not isinstance(kind, str) or kind not in by_kind:
            continue
        for err in itertools.islice(by_kind[kind].iter_errors(part), most - len(errors)):
            err.path.extendleft((i, "parts"))  # (the part's place in the document: parts[i])
            errors.append(err)
    return errors


def validate_mechanism(doc: Any, source: str | Path | None = None) -> Mechanism:
    """Check a parsed mechanism document (or re-check a :class:`Mechanism`); return the typed mechanism.

    Raises:
        MechanismError: The first problem found, naming the field.
    """
    if isinstance(doc, Mechanism):
        doc = doc.to_json()
    if not isinstance(doc, dict) or doc.get("schema") != "cadgen.mechanism":
        raise MechanismError("not a cadgen mechanism.json (no 'schema': 'cadgen.mechanism')", file=source)
    if doc.get("version") != 1:
        v = doc.get("version")
        raise MechanismError(f"mechanism version {snippet(str(v))} is not supported (1)", file=source,
                             field="version")
    check_name(doc.get("name"), file=source, field="name", error=MechanismError)
    errors = sorted(_schema_errors(doc), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        # A part's errors come from its kind's schema; prefer the deepest, most specific one of the first path.
        err = errors[0]
        best = jsonschema.exceptions.best_match(errors)
        if best is not None and list(best.absolute_path)[: len(err.absolute_path)] == list(err.absolute_path):
            err = best
        msg = err.message if len(err.message) <= 160 else err.message[:160] + "..."
        raise MechanismError(msg, file=source, field=field_path(err.absolute_path))
    try:
        mech = Mechanism.from_json(doc)
    except (KeyError, TypeError, ValueError) as exc:  # the schema should have refused it first
        raise MechanismError(f"not a well-formed mechanism: {snippet(str(exc))}", file=source) from None
    _check_references(mech, source)
    _check_kinematics(mech, source)
    return mech


def _check_kinematics(mech: Mechanism, source: str | Path | None) -> None:
    """The joint graph propagates from the crank and every four-bar closes over a whole input turn."""
    import numpy as np

    from cadgen_base.errors import CadgenError
    from solver.fourbar import assembly_margins
    from solver.kinematics import simulate

    try:
        simulate(mech, np.linspace(0.0, 2 * np.pi, 8))
    except CadgenError as exc:
        raise MechanismError(exc.message, file=source, field=exc.field or "joints") from None
    except KeyError as exc:
        raise MechanismError(f"{snippet(str(exc.args[0]))} is needed but missing (a part without a position, "
                             "or a link no joint drives)", file=source, field="joints") from None
    for i, j in enumerate(mech.joints):
        if not isinstance(j, FourBar):
            continue
        b, c, g, h = (float(v) for v in j.bars_mm)
        if b >= g or float(np.min(assembly_margins(b / g, c / g, 1.0, h / g))) < -1e-9:
            raise MechanismError(f"the four-bar {b:g}/{c:g}/{g:g}/{h:g} mm cannot be assembled over a whole turn "
                                 "of its crank", file=source, field=f"joints[{i}].bars_mm")


def _check_references(mech: Mechanism, source: str | Path | None) -> None:
    """Every id a part, joint or limb names exists and is of the right type (fields as in the document)."""
    def fail(msg: str, field: str) -> None:
        raise MechanismError(msg, file=source, field=field)

    parts: dict[str, Part] = {}
    for i, p in enumerate(mech.parts):
        if p.id in parts:
            fail(f"part id {p.id!r} is used twice", f"parts[{i}].id")
        parts[p.id] = p
    links: set[str] = set()
    for i, lk in enumerate(mech.links):
        if lk.id in links or lk.id in parts:
            fail(f"link id {lk.id!r} is used twice", f"links[{i}].id")
        links.add(lk.id)
    if "body" not in links:
        fail("there is no 'body' link", "links")
    limbs: set[str] = set()
    for i, lb in enumerate(mech.limbs):
        if lb.name in limbs:
            fail(f"limb {lb.name!r} appears twice", f"limbs[{i}].name")
        limbs.add(lb.name)
    axles = {k for k, p in parts.items() if isinstance(p, Axle)}
    studs = {k for k, p in parts.items() if isinstance(p, Stud)}
    pins = {k for k, p in parts.items() if isinstance(p, Pin)}
    for i, p in enumerate(mech.parts):
        f = f"parts[{i}]"
        if p.limb is not None and p.limb not in limbs:
            fail(f"limb {p.limb!r} is not in 'limbs'", f + ".limb")
        if p.carrier not in links:
            fail(f"carrier {p.carrier!r} is not a link", f + ".carrier")
        if p.axle is not None and p.axle not in axles and p.axle not in studs and not (
                isinstance(p, Collar) and p.axle in pins):  # a retaining washer on a pin's end
            fail(f"axle {p.axle!r} is not an axle part", f + ".axle")
        if isinstance(p, (Axle, Stud)) and p.axle != p.id:
            fail(f"{'an axle' if isinstance(p, Axle) else 'a stud'}'s 'axle' must be its own id", f + ".axle")
        if isinstance(p, Idler) and not isinstance(parts.get(p.belt), Belt):
            fail(f"{p.belt!r} is not a belt", f + ".belt")
        if isinstance(p, RodFitting) and not isinstance(parts.get(p.rod), (TieRod, Stud)):
            fail(f"{p.rod!r} is not a tie rod or stud", f + ".rod")
        if isinstance(p, Roller) and not (isinstance(parts.get(p.on), Follower)
                                          and isinstance(parts.get(p.track), CamPlate)):
            fail(f"a roller runs on a follower's pin in a cam's track: {p.on!r}, {p.track!r}", f + ".on")
        if isinstance(p, CamPlate) and not isinstance(parts.get(p.track), CamPlate):
            fail(f"{p.track!r} is not a cam plate", f + ".track")
        if isinstance(p, LinkPlate) and p.link not in links:
            fail(f"link {p.link!r} is not a link", f + ".link")
        if isinstance(p, Belt):
            for q in p.pulleys:
                if not isinstance(parts.get(q), Pulley):
                    fail(f"{q!r} is not a pulley", f + ".pulleys")
            if p.pulleys[0] == p.pulleys[1]:
                fail("a belt needs two different pulleys", f + ".pulleys")
        if isinstance(p, BevelPair) and p.shaft not in axles:
            fail(f"shaft {p.shaft!r} is not an axle part", f + ".shaft")
        lo, hi = p.z_mm if p.z_mm is not None else (0.0, 1.0)
        if not lo < hi:
            fail(f"z_mm [{lo}, {hi}] is empty (the first must be below the second)", f + ".z_mm")
    if "crank/shaft" not in axles:
        fail("there is no crank shaft (axle 'crank/shaft')", "parts")
    nodes = set(parts) | links | {"crank"}
    children: set[str] = set()
    for i, j in enumerate(mech.joints):
        f = f"joints[{i}]"
        for end in ("parent", "child"):
            if getattr(j, end) not in nodes:
                fail(f"{end} {getattr(j, end)!r} is neither a part, a link nor the crank", f"{f}.{end}")
        if j.child == j.parent:
            fail("a joint cannot join a part to itself", f + ".child")
        if j.child in children:
            fail(f"{j.child!r} is driven by two joints", f + ".child")
        if j.child == "crank":
            fail("the crank drives; it cannot be driven", f + ".child")
        children.add(j.child)
        if isinstance(j, FourBar) and not isinstance(parts.get(j.coupler), CouplerBar):
            fail(f"coupler {j.coupler!r} is not a coupler bar", f + ".coupler")
        if isinstance(j, BeltDrive) and not isinstance(parts.get(j.belt), Belt):
            fail(f"belt {j.belt!r} is not a belt", f + ".belt")
        if isinstance(j, Mesh):
            for end in ("parent", "child"):
                if not isinstance(parts.get(getattr(j, end)), (SpurGear, Follower)):
                    fail(f"{getattr(j, end)!r} is not a spur gear", f"{f}.{end}")
            # Two gears in mesh turn inversely as their teeth: the model must turn them as they are cut.
            zp, zc = parts[j.parent].teeth, parts[j.child].teeth
            if abs(float(j.ratio) + zp / zc) > 1e-6 * max(1.0, zp / zc):
                fail(f"the ratio {float(j.ratio):g} is not that of the gears' teeth ({zp} and {zc}: "
                     f"{-zp / zc:g})", f + ".ratio")
        if isinstance(j, Cam):
            for end, kind, what in (("parent", CamPlate, "a cam plate"), ("child", Follower, "a follower"),
                                    ("roller", Roller, "a roller")):
                if not isinstance(parts.get(getattr(j, end)), kind):
                    fail(f"{getattr(j, end)!r} is not {what}", f"{f}.{end}")
        carrier = getattr(j, "carrier", None)
        if carrier is not None and carrier not in links:
            fail(f"carrier {carrier!r} is not a link", f + ".carrier")
    for i, lb in enumerate(mech.limbs):
        for k in lb.links:
            if f"{lb.name}/{k}" not in links:
                fail(f"link {lb.name}/{k} is not in 'links'", f"limbs[{i}].links")


def load_mechanism(path: str | Path) -> Mechanism:
    """Read and check a mechanism.json.

    Raises:
        MechanismError: The file is not a regular file within 16 MB, not strict JSON, or not a
            well-formed mechanism (the first problem, with its field).
    """
    _text, doc = load_json_file(path, MAX_MECHANISM_BYTES, "mechanism file", MechanismError)
    return validate_mechanism(doc, path)
