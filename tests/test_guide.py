"""The assembly guide's steps, layer order and pictures, on the walker as built (frame and stand included)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cadgen.writers.guide import assembly_steps, placed_points, stacks, step_pictures, step_scenes
from cadgen_base.errors import CadgenError
from solver.mechanism import StockPart


def test_every_part_is_in_exactly_one_step(framed_walker):
    mech, inst, _, _ = framed_walker
    steps = assembly_steps(mech, inst)
    listed = [p for st in steps for p in st.parts]
    assert len(listed) == len(set(listed))
    unplaced = {p.id for p in mech.parts_of(StockPart)} - {i.id for i in inst}
    assert not unplaced, "every stock part of the walker is a solid now (collars and spacers included)"
    assert set(listed) == {i.id for i in inst}
    assert [st.number for st in steps] == list(range(1, len(steps) + 1))
    titles = [st.title for st in steps]
    assert titles[0] == "Frame" and titles[1] == "Stand" and titles[-1] == "Handle and timing"
    # Every belt's slack is stated once, in the step that puts it on.
    from solver.mechanism import Belt

    said = [c for st in steps for c in st.checks if c.startswith("Belt ")]
    assert len(said) == len(list(mech.parts_of(Belt))) > 0
    for limb in mech.limbs:  # each limb from its root module outward
        first = [next(k for k, st in enumerate(steps) if st.limb == limb.name and f"module {m}" in st.title)
                 for m in limb.modules]
        assert first == sorted(first), limb.name


def test_a_stock_part_without_a_solid_goes_with_its_shaft(framed_walker):
    """A document of an older cadgen lists an axle's collars as one part without a place: still in the guide,
    in the step that puts its axle in."""
    from solver.mechanism import Axle, Collar

    mech, inst, _, _ = framed_walker
    ax = next(a for a in mech.parts_of(Axle) if a.limb == "left_leg" and a.id.endswith("m1/axle_A"))
    loose = Collar(id=ax.id + "/collars", catalog_id="COLLAR-5", quantity=2, limb=ax.limb, module=ax.module,
                   carrier=ax.carrier, axle=ax.id)
    steps = assembly_steps(mech.replace(parts=mech.parts + (loose,)), inst)
    step = next(st for st in steps if loose.id in st.parts)
    assert ax.id in step.parts


def test_a_part_the_guide_does_not_know_fails_the_build(framed_walker):
    mech, inst, _, _ = framed_walker
    stray = dataclasses.replace(inst[0], id="gizmo/1", limb=None, group="gizmos", kind="gizmo", axle=None)
    with pytest.raises(CadgenError, match="no step for 1 parts: gizmo/1"):
        assembly_steps(mech, inst + [stray])


def test_every_driven_module_has_a_swing_check(framed_walker):
    mech, inst, _, _ = framed_walker
    steps = assembly_steps(mech, inst)
    for limb in mech.limbs:
        for m in limb.modules:
            step = next(st for st in steps if st.limb == limb.name and f"module {m}: gears" in st.title)
            swing = [c for c in step.checks if " swings " in c]
            assert len(swing) == 1, (limb.name, m)
            deg = float(swing[0].split(" swings ")[1].split(" deg")[0])
            assert 5 < deg < 180


def test_layer_order_is_read_off_the_solids(framed_walker):
    mech, inst, mans, _ = framed_walker
    steps = assembly_steps(mech, inst)
    points = placed_points(inst, mans, 0)
    shafts = stacks(mech, inst, points, steps)
    axle = shafts["left_leg/m1/axle_D"]
    names = [layer.part for layer in axle.layers]
    assert {"left_leg/body_plate", "left_leg/bearing_plate", "left_leg/m1/D"} <= set(names)
    for a, b in zip(axle.layers, axle.layers[1:]):
        assert b.start_mm >= a.end_mm - 0.15, (a, b)  # stacked, not overlapping
    for layer in axle.layers:  # every layer is on the shaft (a plate's face may stand proud of its end)
        assert layer.end_mm > 0.5 and layer.start_mm < axle.length_mm - 0.5, layer
    # Plant a defect: slide the drive pulley 10 mm along its axle; the layer list must follow.
    before = next(layer for layer in axle.layers if layer.part == "left_leg/drive/pulley")
    direction = np.asarray(next(lm for lm in mech.limbs if lm.name == "left_leg").normal, dtype=float)
    moved = dict(points)
    moved["left_leg/drive/pulley"] = points["left_leg/drive/pulley"] + 10 * direction
    after = next(layer for layer in stacks(mech, inst, moved, steps)["left_leg/m1/axle_D"].layers
                 if layer.part == "left_leg/drive/pulley")
    assert abs(abs(after.start_mm - before.start_mm) - 10) < 0.2


def test_every_step_shows_its_parts(framed_walker):
    """Each step's picture draws its new parts where they can be seen (not hidden behind the frame)."""
    from cadgen.render import rasterize

    mech, inst, mans, _ = framed_walker
    steps = assembly_steps(mech, inst)
    placed = {i.id for i in inst}
    scenes = step_scenes(mech, inst, mans, steps, 0)
    assert len(scenes) == len(steps)
    for st, sc in zip(steps, scenes):
        assert sc.new == len([p for p in st.parts if p in placed]), st.title
        _, ids = rasterize(list(sc.meshes), 320, 215, sc.azimuth_deg, view_points=sc.view_points)
        seen = int(((ids >= 0) & (ids < sc.new)).sum())
        assert seen > 40, f"step {st.number} ({st.title}): {seen} pixels of its parts visible"


def test_step_pictures_are_pngs(framed_walker):
    import io

    from PIL import Image

    mech, inst, mans, _ = framed_walker
    pics = step_pictures(mech, inst, mans, assembly_steps(mech, inst)[:2], 0, width=200, height=140)
    assert [Image.open(io.BytesIO(p)).size for p in pics] == [(200, 140)] * 2


def test_tools_follow_the_bought_parts():
    """Hex keys from the collars' and pulleys' set screws, spanners from the nuts (ISO sizes)."""
    from cadgen.writers.guide import tools
    from parts_catalog import load_catalog

    cat = load_catalog()
    rows = [{"source": "catalog", "kind": "collar", "catalog_id": "COLLAR-8"},
            {"source": "catalog", "kind": "pulley", "catalog_id": "GT2-16T-6-B5"},
            {"source": "catalog", "kind": "hex_nut", "catalog_id": "M4-NUT"},
            {"source": "catalog", "kind": "rod", "catalog_id": "ROD-5-300"}]
    said = tools(rows, cat)
    assert any(t.startswith("hex key 1.5 mm for the M3") for t in said)  # the pulley's grub screw
    assert any(t.startswith("hex key 2 mm for the M4") for t in said)  # COLLAR-8's M4 set screw
    assert any(t.startswith("spanner 7 mm") for t in said) and any("hacksaw" in t for t in said)
    assert not any("glue" in t for t in said)  # no laser parts, no pins
    assert tools([], cat) == []
