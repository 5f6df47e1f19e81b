"""The typed mechanism model: JSON round trip to the same bytes, the published schema, lookups, dispatch."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jsonschema
import pytest

from cadgen.mechfile import load_mechanism, schema
from solver.mechanism import (
    Axle, Bar, Belt, Body, Collar, FourBar, LaserPart, LimbLink, LinkPlate, Mechanism, Mesh, Part, Pulley, SpurGear,
    StockPart, dumps)
from solver.mechanism.model import JOINT_TYPES, PART_TYPES

DATA = Path(__file__).resolve().parent / "data" / "mechanisms"
# Written by `cadgen solve` of each example before the typed model existed (commit d979b12); the solve of the
# walker against its file is in test_api.py.
EXAMPLES = ("walker", "runner", "walker_cc", "jumping_jacks")


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_example_round_trips_to_the_same_bytes(name):
    text = (DATA / f"{name}.json").read_text()
    mech = Mechanism.from_json(json.loads(text))
    assert dumps(mech) == text
    # and through the checked reader the CAD layer uses
    assert load_mechanism(DATA / f"{name}.json").dumps() == text


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_published_schema_accepts_every_example(name):
    jsonschema.Draft202012Validator(schema()).validate(json.loads((DATA / f"{name}.json").read_text()))


def test_the_schema_knows_every_kind_the_model_has():
    text = json.dumps(schema())
    for kind in list(PART_TYPES) + list(JOINT_TYPES):
        assert f'"{kind}"' in text, kind


def test_the_schema_knows_every_field_of_every_part_kind():
    """A field the model writes and the schema does not know makes ``mechanism.json`` unreadable (a bushing's
    ``through`` once did): every field a part kind declares itself, optional ones too, is a property of that
    kind's schema. (The base class's optional fields, a place or layer some kinds never have, are left to the
    examples' validation.)"""
    rules = {r["if"]["properties"]["kind"]["const"]: r["then"]
             for r in schema()["properties"]["parts"]["items"]["allOf"]}
    for kind, cls in PART_TYPES.items():
        own = set(cls.__dict__.get("__annotations__", {}))
        declared = {f.name for f in dataclasses.fields(cls) if f.name in own and f.metadata.get("json") != "never"}
        assert not declared - set(rules[kind]["properties"]), (kind, declared - set(rules[kind]["properties"]))


def test_types_and_lookups():
    mech = load_mechanism(DATA / "jumping_jacks.json")
    kinds = {type(p) for p in mech.parts}
    assert {Axle, SpurGear, Pulley, Belt, Collar, LinkPlate} <= kinds
    assert all(isinstance(p, (LaserPart, StockPart)) for p in mech.parts)
    assert all(p.source == ("laser" if isinstance(p, LaserPart) else "catalog") for p in mech.parts)
    assert isinstance(mech.link("body"), Body) and isinstance(mech.link("left_leg/l1"), LimbLink)
    gear = mech.part("left_leg/m1/D")
    assert isinstance(gear, SpurGear) and gear.teeth >= 14 and isinstance(mech.part(gear.axle), Axle)
    assert gear in mech.on_axle(gear.axle)
    assert all(isinstance(b, Bar) for b in mech.parts_of(Bar, "left_leg"))
    assert len(list(mech.joints_of(FourBar))) == len(list(mech.joints_of(Mesh))) == 8
    assert mech.limb("left_arm").plane == "coronal" and mech.limb("left_leg").plane == "sagittal"
    assert mech.status == "optimal"
    with pytest.raises(KeyError):
        mech.part("nope")


def test_the_model_is_frozen_and_replace_keeps_the_rest():
    mech = load_mechanism(DATA / "walker.json")
    gear = mech.part("left_leg/m1/D")
    with pytest.raises(dataclasses.FrozenInstanceError):
        gear.teeth = 15  # type: ignore[misc]
    moved = mech.replace_part(dataclasses.replace(gear, teeth=gear.teeth + 1))
    assert moved.part(gear.id).teeth == gear.teeth + 1 and mech.part(gear.id).teeth == gear.teeth
    assert len(moved.parts) == len(mech.parts)
    doc, new = json.loads(mech.dumps()), json.loads(moved.dumps())
    diff = [i for i, (a, b) in enumerate(zip(doc["parts"], new["parts"])) if a != b]
    assert [doc["parts"][i]["id"] for i in diff] == [gear.id]


def test_optional_keys_stay_absent_and_nulls_stay_null():
    mech = load_mechanism(DATA / "walker.json")
    doc = mech.to_json()
    by_id = {p["id"]: p for p in doc["parts"]}
    assert "angle0_rad" not in by_id["left_leg/m1/D"] and "angle0_rad" in by_id["left_leg/m1/A"]
    assert "position_mm" not in by_id["crank/shaft"] and by_id["left_leg/m1/H"]["axle"] is None
    assert "axle" not in by_id["left_leg/drive/belt"]
    assert mech.part("left_leg/m1/D").angle0 == 0.0


def test_an_unknown_kind_or_field_is_refused():
    doc = json.loads((DATA / "walker.json").read_text())
    bad = json.loads(json.dumps(doc))
    bad["parts"][0]["kind"] = "flux_capacitor"
    with pytest.raises(KeyError):
        Mechanism.from_json(bad)
    bad = json.loads(json.dumps(doc))
    bad["parts"][0]["colour"] = "red"
    with pytest.raises(KeyError, match="colour"):
        Mechanism.from_json(bad)
    bad = json.loads(json.dumps(doc))
    next(p for p in bad["parts"] if p["kind"] == "spur_gear")["source"] = "catalog"
    with pytest.raises(ValueError, match="laser"):
        Mechanism.from_json(bad)


def test_every_part_kind_has_one_class():
    assert all(issubclass(c, Part) and c.KIND == k for k, c in PART_TYPES.items())
    assert len(set(PART_TYPES.values())) == len(PART_TYPES)


def test_solving_the_walker_gives_the_stored_bytes(walker_solution):
    """cadgen.solve of the shipped walker writes exactly the stored mechanism.json (the solve is deterministic)."""
    assert walker_solution.mechanism.dumps() == (DATA / "walker.json").read_text()


def test_each_part_checked_by_its_kind_finds_what_the_published_schema_finds():
    """Validation checks a part against its own kind's schema (read from the published schema's if/then on
    ``kind``) instead of trying every kind's: on mutated parts (seeded) it finds the same errors, at the same
    places. (Only a part with no kind at all differs: the published schema's if/then all match it and list
    every kind's missing fields; checked by kind it is just "'kind' is a required property".)"""
    import copy
    import itertools
    import random

    from cadgen.inputs import strict_validator
    from cadgen.mechfile import _schema_errors

    doc = json.loads((DATA / "walker.json").read_text())
    one_of_each = {}
    for p in doc["parts"]:
        one_of_each.setdefault(p["kind"], p)
    doc["parts"] = list(one_of_each.values())
    published = strict_validator(schema())
    rng = random.Random(14)
    found = 0
    for _ in range(100):
        d = copy.deepcopy(doc)
        part = rng.choice(d["parts"])
        key = rng.choice([k for k in part if k != "kind"])
        if rng.random() < 0.25:
            del part[key]
        else:
            part[key] = rng.choice([None, -1, "x", 1e9, [], {}, 0.5, True, "../x"])
        if rng.random() < 0.2:
            part["stray"] = 1
        want = sorted((tuple(map(str, e.absolute_path)), e.message) for e in
                      itertools.islice(published.iter_errors(d), 200))
        got = sorted((tuple(map(str, e.absolute_path)), e.message) for e in _schema_errors(d))
        assert got == want, (key, want[:3], got[:3])
        found += bool(want)
    assert found > 60  # most mutations are errors: the comparison is not of empty lists
