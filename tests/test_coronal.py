"""Coronal limbs (the jumping jacks' arms): mitre drive, placement clear of the legs, a clean turn."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT, own_extent, put_back

from cadgen.collide import check_collisions
from cadgen.design import load_design
from cadgen.fabrication import Fabrication
from parts_catalog import load_catalog
from solver.fourbar import coupler_pivot_clearance
from solver.layout import LayoutSettings, crank_trace
from solver.mechanism.build import _sagittal_sweep

CAT = load_catalog()


@pytest.fixture(scope="module")
def solved():
    from cadgen.api import solve

    return solve(load_design(ROOT / "examples" / "jumping_jacks" / "design.json")).mechanism


@pytest.fixture(scope="module")
def mech(solved):
    """The document (mechanism.json as written): these tests check its numbers."""
    return solved.to_json()


def test_the_arms_are_coronal_and_driven_through_a_mitre_pair(mech):
    arms = [lb for lb in mech["limbs"] if lb["name"].endswith("arm")]
    assert [lb["plane"] for lb in arms] == ["coronal", "coronal"]
    crank = np.asarray(mech["crank"]["position_mm"], dtype=float)
    parts = {p["id"]: p for p in mech["parts"]}
    for lb in arms:
        bevel = parts[f"{lb['name']}/drive/bevel_pair"]
        axle = parts[bevel["axle"]]
        assert bevel["shaft"] == "crank/shaft"
        assert parts[f"{lb['name']}/drive/crank_pulley"]["axle"] == axle["id"]
        # The pair's apex is on the crank shaft: a distance crank_x - plane_x behind the plane, at the trace.
        o = np.asarray(lb["origin_mm"], dtype=float)
        assert bevel["shaft_z_mm"] == pytest.approx(crank[0] - o[0])
        e1, e2 = (np.asarray(lb[k], dtype=float) for k in ("e1", "e2"))
        d = crank_trace("coronal", o, crank) - o
        assert axle["position_mm"] == pytest.approx([d @ e1, d @ e2])
        assert bevel["position_mm"] == pytest.approx(axle["position_mm"])
        # The output axle reaches from the output gear (in front of the shaft) to the body plate.
        r = CAT.get(bevel["catalog_id"]).pitch_diameter_mm / 2
        assert axle["z_mm"][0] == pytest.approx(bevel["shaft_z_mm"] + r - CAT.get(bevel["catalog_id"]).face_width_mm)
        assert axle["z_mm"][0] - bevel["shaft_z_mm"] > 2.5 + 1.0  # clear of the 5 mm crank shaft
        assert axle["z_mm"][1] >= mech["sheet"]["thickness_mm"]
        # and no further: it is cut from stock (the plane moved forward only as far as the legs need).
        longest = max(a.stock_length_mm for a in CAT.axles if a.diameter_mm == axle["diameter_mm"]
                      and a.profile in ("round", "d_shaft"))
        assert axle["z_mm"][1] - axle["z_mm"][0] <= longest


def test_the_arm_stacks_are_in_front_of_all_the_legs_sweep(mech, solved):
    reach, outer, _ = _sagittal_sweep(solved, CAT)
    legs = [lb for lb in mech["limbs"] if lb["plane"] == "sagittal"]
    assert legs and reach > max(lb["origin_mm"][0] for lb in legs)  # the legs reach forward of the hips
    for lb in mech["limbs"]:
        if lb["plane"] != "coronal":
            continue
        mine = [p for p in mech["parts"] if p.get("limb") == lb["name"] and "z_mm" in p and p["kind"] != "axle"
                and p["kind"] != "bevel_pair"]
        front = lb["origin_mm"][0] + min(z for p in mine for z in p["z_mm"])
        assert front >= reach  # + the 2 mm gap
        assert abs(lb["origin_mm"][1]) > outer  # the output axle passes outside the leg stacks


def test_every_coupler_clears_its_pivot(mech):
    s = LayoutSettings()
    need = s.bar_width_mm / 2 + s.pivot_radius_mm + 1.0
    for j in mech["joints"]:
        if j["kind"] == "fourbar":
            b, c, g, h = j["bars_mm"]
            # Bars are cut to 0.01 mm after the MIP: allow that much.
            assert coupler_pivot_clearance(b, c, g, h, j["branch"]) >= need - 0.02, j["child"]


def test_jumping_jacks_turn_without_a_collision(solved):
    rep = check_collisions(solved, Fabrication(), 24)
    # Without its frame the mitre pairs' output axles have no bracket (their second bearing and stop): only
    # they are loose (the framed assembly's test holds them).
    assert not rep.collisions and not rep.unsupported and not rep.unrealised, [(c.a, c.b) for c in rep.collisions]
    assert {u["axle"] for u in rep.unheld} == {f"{g}/drive/axle" for g in ("left_arm", "right_arm")}
    assert rep.min_clearance_mm > 0.5
    assert rep.closest is not None and rep.closest["clearance_mm"] == pytest.approx(rep.min_clearance_mm)


def test_the_mitre_pair_turns_the_arm_the_way_the_model_says(mech):
    import build123d as bd

    from cadgen.cad import _bevel_solid

    crank_sense = mech["crank"]["sense"]
    for lb in mech["limbs"]:
        if lb["plane"] != "coronal":
            continue
        bevel = next(p for p in mech["parts"] if p["id"] == f"{lb['name']}/drive/bevel_pair")
        solid = _bevel_solid(CAT.get(bevel["catalog_id"]), bevel["shaft_side"])
        # Below the apex (local z < 0) there is only the shaft's gear: which side of the apex is it on?
        below = solid & bd.Box(40, 40, 20, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MAX))
        y_side = np.sign(below.center().Y)  # local y is the limb's e2, the body's +y for a coronal plane
        assert np.asarray(lb["e2"]) == pytest.approx([0, 1, 0])
        # Pitch-point velocities (derivation in solver.mechanism): the output turns with the shaft when the
        # shaft's gear is on the -y side, against it on +y. The shaft turns crank_sense * c about +y.
        output_sense = crank_sense * (1 if y_side < 0 else -1)
        drive = next(j for j in mech["joints"] if j["kind"] == "drive" and j["child"] == f"{lb['name']}/drive/crank_pulley")
        assert output_sense == drive["ratio"]


@pytest.fixture(scope="module")
def framed(solved):
    """The jumping jacks as built, frame and stand included, at 24 crank angles."""
    import math

    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.frame import apply_frame
    from solver.kinematics import simulate

    poses = simulate(solved, 2 * math.pi * np.arange(24) / 24)
    inst = part_instances(solved, Fabrication(), poses)
    return apply_frame(solved, Fabrication(), inst, part_manifolds(inst), poses)


def _remade(mech, inst, mans, n):
    """The instances with the frame's parts and body plates made again for ``mech`` (and their meshes)."""
    from cadgen.cad import frame_instances
    from cadgen.collide import part_manifolds

    fresh = {i.id: i for i in frame_instances(mech, Fabrication(), n)}
    pairs = [(fresh.get(i.id, i), None if i.id in fresh else m) for i, m in zip(inst, mans)]
    new = iter(part_manifolds([i for i, m in pairs if m is None]))
    return [i for i, _ in pairs], [m if m is not None else next(new) for _, m in pairs]


def test_the_arm_plates_stand_on_the_base_by_their_own_feet(framed):
    from solver.mechanism import BasePlate

    mech, inst, mans, plan = framed
    assert plan.status == "joined" and not plan.unjoined
    (base,) = mech.parts_of(BasePlate)
    assert {g for g, _, _ in base.side_feet} == {"left_arm", "right_arm", "left_arm/mitre_bracket",
                                                 "right_arm/mitre_bracket", "left_arm/bearing_plate",
                                                 "right_arm/bearing_plate"}
    assert {"left_arm", "right_arm"} <= set(plan.feet)
    rep = check_collisions(mech, Fabrication(), 24, instances=inst, manifolds=mans)
    assert rep.ok, ([(c.a, c.b) for c in rep.collisions], rep.unsupported, rep.unheld)
    tabs = {f["a"] for f in rep.fits if f["kind"] == "tab"} | {f["b"] for f in rep.fits if f["kind"] == "tab"}
    assert {"left_arm/body_plate", "right_arm/body_plate"} <= tabs  # verified in their slots, not skipped
    # Planted: the arms' feet moved 30 mm along the base, their tabs off the slots cut for them.
    moved = tuple((g, y0 + 30.0, y1 + 30.0) for g, y0, y1 in base.side_feet if "/" not in g)
    moved += tuple(f for f in base.side_feet if "/" in f[0])
    bad = mech.replace_part(dataclasses.replace(base, side_feet=moved))
    inst2, mans2 = _remade(bad, inst, mans, 24)
    hit = check_collisions(bad, Fabrication(), 24, instances=inst2, manifolds=mans2)
    assert {frozenset((f"{g}/body_plate", base.id)) for g, _, _ in moved if "/" not in g} <= {frozenset((c.a, c.b))
                                                                              for c in hit.collisions}


def test_each_arm_s_two_standing_plates_are_tied_by_two_braces(framed):
    """A coronal arm's body plate and bearing plate, each standing on its own foot, are tied to each other by
    two tie rods along their normal, at least BRACE_SPACING_MM apart, clamped on every face; the check verifies
    them as fits. Planted: a brace moved into the arm's gear D runs into it."""
    from cadgen.frame import BRACE_SPACING_MM
    from solver.mechanism import TieRod

    mech, inst, mans, plan = framed
    assert set(plan.braced) == {"left_arm", "right_arm"}, plan.notes
    rep = check_collisions(mech, Fabrication(), 24, instances=inst, manifolds=mans)
    assert rep.ok
    fits = {(f["a"], f["b"], f["kind"]) for f in rep.fits}
    for g in plan.braced:
        braces = [r for r in mech.parts_of(TieRod) if r.id.startswith(f"frame/{g}_brace_")]
        assert len(braces) == 2
        nrm = np.asarray(mech.limb(g).normal, dtype=float)
        starts = [np.asarray(r.start_mm, dtype=float) for r in braces]
        for r in braces:
            assert abs(abs(float(np.asarray(r.axis) @ nrm)) - 1.0) < 1e-9
            assert r.plates == (f"{g}/body_plate", f"{g}/bearing_plate") and len(r.faces_mm) == 4
            assert {(r.id, q, "frame") for q in r.plates} <= fits
            assert {(f"{r.id}/washers", q, "clamp") for q in r.plates} <= fits
        gap = starts[1] - starts[0]
        assert np.linalg.norm(gap - (gap @ nrm) * nrm) >= BRACE_SPACING_MM - 1e-6
    assert "left_arm: " not in " ".join(plan.notes) and "unbraced" not in " ".join(plan.notes)
    # Planted: brace 1 of the left arm moved into the arm's gear D (seen along the plates' normal: inside its
    # pitch circle, on the side away from the joint's pivot, clear of the plates' holes).
    rod = mech.part("frame/left_arm_brace_1")
    lb = mech.limb("left_arm")
    ax, piv, gear = (mech.part(f"left_arm/m1/{k}") for k in ("axle_D", "pivot_J", "D"))
    at = np.asarray(ax.position_mm, dtype=float)
    away = at - np.asarray(piv.position_mm, dtype=float)
    uv = at + 0.75 * float(gear.module_mm) * gear.teeth / 2 * away / np.linalg.norm(away)
    pt = np.asarray(lb.origin_mm) + uv[0] * np.asarray(lb.e1) + uv[1] * np.asarray(lb.e2)
    nrm = np.asarray(lb.normal, dtype=float)
    start = np.asarray(rod.start_mm, dtype=float)
    moved = pt + ((start - pt) @ nrm) * nrm
    bad = mech.replace_part(dataclasses.replace(rod, start_mm=tuple(float(v) for v in moved)))
    inst2, mans2 = _remade(bad, inst, mans, 24)
    hit = check_collisions(bad, Fabrication(), 24, instances=inst2, manifolds=mans2)
    assert any(rod.id in (c.a, c.b) and "left_arm/" in c.a + c.b for c in hit.collisions), hit.collisions[:5]


def _without(mech, inst, mans, ids):
    """The mechanism, instances and meshes with the parts ``ids`` taken out."""
    keep = [k for k, i in enumerate(inst) if i.id not in ids]
    return (mech.replace(parts=tuple(p for p in mech.parts if p.id not in ids)), [inst[k] for k in keep],
            [mans[k] for k in keep])


def test_a_bracket_on_the_base_holds_each_mitre_output_axle(framed):
    """The arm's output axle runs some 380 mm forward from the crank shaft to the arm's plate: a bracket
    standing on the base just past the output gear's hub is its second bearing, and the gear's hub, a washer
    and a collar hold it along its length against the bracket's two faces."""
    from solver.mechanism import BearingPlate, Collar, Spacer

    mech, inst, mans, _ = framed
    rep = check_collisions(mech, Fabrication(), 24, instances=inst, manifolds=mans)
    assert rep.ok, ([(c.a, c.b) for c in rep.collisions], rep.unheld)
    fits = {(f["a"], f["b"], f["kind"]) for f in rep.fits}
    for g in ("left_arm", "right_arm"):
        bevel = mech.part(f"{g}/drive/bevel_pair")
        bracket = mech.part(f"{g}/mitre_bracket")
        assert isinstance(bracket, BearingPlate) and bracket.crank is False and bracket.axles == (bevel.axle,)
        g_cat = CAT.get(bevel.catalog_id)
        # Past the gear's back face and hub, a washer between; far from the body plate (the other bearing).
        assert bracket.z_mm[0] == pytest.approx(bevel.shaft_z_mm + g_cat.pitch_diameter_mm / 2
                                                + g_cat.hub_length_mm + 1.0)
        assert -bracket.z_mm[1] >= 15.0
        assert (bevel.axle, bracket.id, "bearing") in fits and (bracket.id, "frame/base", "tab") in fits
        washer, collar = mech.part(f"{bracket.id}/washer"), mech.part(f"{bracket.id}/collar")
        assert isinstance(washer, Spacer) and washer.z_mm[1] == pytest.approx(bracket.z_mm[0])
        assert isinstance(collar, Collar) and collar.z_mm[0] == pytest.approx(bracket.z_mm[1])
    # Planted: the collars left off, then the brackets themselves: each output axle is then loose.
    for ids in ({f"{g}/mitre_bracket/collar" for g in ("left_arm", "right_arm")},
                {f"{g}/mitre_bracket{s}" for g in ("left_arm", "right_arm") for s in ("", "/washer", "/collar")}):
        m2, i2, ms2 = _without(mech, inst, mans, ids)
        bad = check_collisions(m2, Fabrication(), 24, instances=i2, manifolds=ms2)
        assert {u["axle"] for u in bad.unheld} >= {"left_arm/drive/axle", "right_arm/drive/axle"}, bad.unheld


def test_each_arm_root_axle_turns_in_two_plates_and_one_left_out_tilts(framed):
    """A coronal arm's root axles carry parts on both faces of its body plate (gear D above, pulleys below), so
    no bushing fits them: a bearing plate beyond the stack's inner end, standing on the base on a foot of its
    own, is their second bearing (the bearings' outer faces at least 15 mm apart). Planted: an axle taken off
    the bearing plate is reported as one that could tilt; the arm's crank-bar axle keeps its bushing."""
    from cadgen.collide import MIN_SUPPORT_SPAN_MM, fits, unsupported_axles
    from solver.mechanism import BearingPlate, Spacer

    mech, inst, mans, plan = framed
    assert not plan.single, plan.single
    fl = fits(mech, inst)
    assert unsupported_axles(mech, fl) == []
    for g in ("left_arm", "right_arm"):
        plate = mech.part(f"{g}/bearing_plate")
        assert isinstance(plate, BearingPlate) and plate.crank is False
        assert {f"{g}/m1/axle_D", f"{g}/m1/pivot_J"} <= set(plate.axles)
        for aid in (f"{g}/m1/axle_D", f"{g}/m1/pivot_J"):
            assert float(mech.part(aid).z_mm[0]) <= plate.z_mm[0] + 1e-6  # reaches through it
        # From the bearing plate's far face to the body plate's (0 to T along the limb's normal).
        assert float(mech.sheet.thickness_mm) - float(plate.z_mm[0]) >= MIN_SUPPORT_SPAN_MM
        assert any(isinstance(q, Spacer) and q.in_plate for q in mech.on_axle(f"{g}/m1/axle_A"))
    plate = mech.part("left_arm/bearing_plate")
    off = mech.replace_part(dataclasses.replace(plate, axles=tuple(a for a in plate.axles
                                                                   if a != "left_arm/m1/axle_D")))
    assert [u["axle"] for u in unsupported_axles(off, fits(off, inst))] == ["left_arm/m1/axle_D"]


def test_arms_whose_hands_cross_overhead_are_stacked_and_collide_in_one_plane(tmp_path):
    """The jumping jacks with both arms raised a further 90 deg sideways: overhead each hand passes the other's
    shoulder, so the forearms sweep over each other's ground and the second arm's stack goes in front of the
    first's. Planted back in the first's plane (with its mitre pair and output axle), the check finds the two
    arms colliding (seen: the forearms' plates 3 mm into each other at 255-300 deg of the crank)."""
    from variants import raised, write_variant

    from cadgen.api import solve
    from solver.mechanism.build import _plan_overlap, _stack_extent

    design = write_variant(ROOT / "examples" / "clips" / "23_15.bvh", raised("LeftArm", "RightArm", 90.0), tmp_path)
    mech = solve(design).mechanism
    a, b = sorted((lb for lb in mech.limbs if lb.name.endswith("arm")), key=lambda lb: lb.origin_mm[0])
    assert (a.plane, b.plane) == ("coronal", "coronal")
    assert _plan_overlap(mech, CAT, a, b, 2.0)
    assert b.origin_mm[0] + own_extent(mech, b)[0] >= a.origin_mm[0] + _stack_extent(mech, a.name)[1]
    samples = 4  # every 90 deg: the hands cross at 270
    rep = check_collisions(mech, Fabrication(), samples)
    assert not rep.collisions, rep.collisions[:3]
    planted = put_back(mech, b, a)
    bad = check_collisions(planted, Fabrication(), samples)
    assert any({c.a.split("/")[0], c.b.split("/")[0]} == {"left_arm", "right_arm"} for c in bad.collisions)
