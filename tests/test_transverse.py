"""Transverse limbs (the arms_out example: 07_01 with both arms held out sideways): each arm driven from the crank
shaft through a mitre pair and a vertical output axle, its stack above everything the legs sweep, a clean turn;
arms that swing across each other's ground stacked one above the other."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT, own_extent, put_back

from cadgen.collide import check_collisions
from cadgen.design import load_design
from cadgen.fabrication import Fabrication
from parts_catalog import load_catalog
from solver.layout import crank_trace
from solver.mechanism.build import _plan_overlap, _sagittal_sweep, _stack_extent

CAT = load_catalog()
SAMPLES = 24


@pytest.fixture(scope="module")
def solved():
    from cadgen.api import solve

    return solve(load_design(ROOT / "examples" / "arms_out" / "design.json")).mechanism


def _arms(mech):
    return [lb for lb in mech.limbs if lb.name.endswith("arm")]


def test_the_arms_are_transverse_and_driven_up_from_the_crank_shaft(solved):
    from cadgen.mechfile import validate_mechanism

    # Every part placed: the mitre pair and its axle have their positions (mechanism.json once left them out).
    validate_mechanism(solved.to_json())
    arms = _arms(solved)
    assert [lb.plane for lb in arms] == ["transverse", "transverse"]
    crank = np.asarray(solved.crank.position_mm, dtype=float)
    for lb in arms:
        bevel = solved.part(f"{lb.name}/drive/bevel_pair")
        axle = solved.part(bevel.axle)
        assert solved.part(f"{lb.name}/drive/crank_pulley").axle == axle.id
        o = np.asarray(lb.origin_mm, dtype=float)
        assert np.asarray(lb.normal) == pytest.approx([0, 0, 1])  # the output axle is vertical
        # The pair's apex is on the crank shaft, crank_z - plane_z below the plane, under the trace.
        assert bevel.shaft_z_mm == pytest.approx(crank[2] - o[2], abs=0.01)
        d = crank_trace("transverse", o, crank) - o
        e1, e2 = (np.asarray(v, dtype=float) for v in (lb.e1, lb.e2))
        assert axle.position_mm == pytest.approx([d @ e1, d @ e2], abs=0.01)
        assert bevel.position_mm == pytest.approx(axle.position_mm)
        r = CAT.get(bevel.catalog_id).pitch_diameter_mm / 2
        assert axle.z_mm[0] == pytest.approx(bevel.shaft_z_mm + r - CAT.get(bevel.catalog_id).face_width_mm)
        assert axle.z_mm[1] >= solved.sheet.thickness_mm  # through the arm's body plate
        longest = max(a.stock_length_mm for a in CAT.axles if a.diameter_mm == axle.diameter_mm
                      and a.profile in ("round", "d_shaft"))
        assert axle.z_mm[1] - axle.z_mm[0] <= longest  # cut from stock


def test_the_arm_stacks_are_above_everything_the_legs_sweep(solved):
    _, outer, top = _sagittal_sweep(solved, CAT)
    legs = [lb for lb in solved.limbs if lb.plane == "sagittal"]
    assert legs and top > max(lb.origin_mm[2] for lb in legs)  # the legs' plates reach above the hips
    for lb in _arms(solved):
        assert lb.origin_mm[2] + own_extent(solved, lb)[0] >= top  # + the 2 mm gap
        assert abs(lb.origin_mm[1]) > outer  # the output axle passes outside the leg stacks


def test_the_mitre_pair_turns_the_arm_the_way_the_model_says(solved):
    import build123d as bd

    from cadgen.cad import _bevel_solid

    for lb in _arms(solved):
        bevel = solved.part(f"{lb.name}/drive/bevel_pair")
        solid = _bevel_solid(CAT.get(bevel.catalog_id), bevel.shaft_side)
        below = solid & bd.Box(40, 40, 20, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MAX))
        y_side = np.sign(below.center().Y)  # local y is e2, the body's +y in a transverse plane too
        assert np.asarray(lb.e2) == pytest.approx([0, 1, 0])
        # Pitch-point velocities with the output along +z: the shaft's gear at (0, s r, 0) about +y and the
        # output's at (0, 0, r) about +z meet at (0, s r, r), where they move alike when w_out = -s w_shaft.
        output_sense = solved.crank.sense * (1 if y_side < 0 else -1)
        drive = next(j for j in solved.joints if j.kind == "drive" and j.child == f"{lb.name}/drive/crank_pulley")
        assert output_sense == drive.ratio


def test_arms_out_turns_without_a_collision(solved):
    rep = check_collisions(solved, Fabrication(), SAMPLES)
    # Without its frame the mitre pairs' output axles have no bracket (their second bearing and stop): only
    # they are loose (the framed assembly's test holds them).
    assert not rep.collisions and not rep.unsupported and not rep.unrealised, [(c.a, c.b) for c in rep.collisions]
    assert {u["axle"] for u in rep.unheld} == {f"{g}/drive/axle" for g in ("left_arm", "right_arm")}
    assert rep.min_clearance_mm >= 0.9


def test_arms_held_across_the_chest_are_stacked_and_collide_at_one_height(tmp_path):
    """Raised the other way (-90 deg) both arms swing across the chest: each sweeps the other's ground, so the
    second arm's stack goes above the first's; planted back at one height, the check finds them colliding."""
    from variants import raised, write_variant

    from cadgen.api import solve

    design = write_variant(ROOT / "examples" / "clips" / "07_01.bvh", raised("LeftArm", "RightArm", -90.0),
                           tmp_path)
    mech = solve(design).mechanism
    a, b = sorted(_arms(mech), key=lambda lb: lb.origin_mm[2])
    assert (a.plane, b.plane) == ("transverse", "transverse")
    assert _plan_overlap(mech, CAT, a, b, 2.0)
    assert b.origin_mm[2] + own_extent(mech, b)[0] >= a.origin_mm[2] + _stack_extent(mech, a.name)[1]
    rep = check_collisions(mech, Fabrication(), SAMPLES)
    assert not rep.collisions and {u["axle"] for u in rep.unheld} <= {"left_arm/drive/axle", "right_arm/drive/axle"}
    # Planted: the upper arm put back at the lower one's height (with its mitre pair and axle along).
    planted = put_back(mech, b, a)
    bad = check_collisions(planted, Fabrication(), SAMPLES)
    assert any({c.a.split("/")[0], c.b.split("/")[0]} == {"left_arm", "right_arm"} for c in bad.collisions)


def test_the_shipped_clip_is_the_walk_with_its_arms_raised():
    """examples/arms_out/arms_out.bvh is made from 07_01 by ``variants.raised`` (as examples/clips/README.md
    says)."""
    from variants import bvh_text, raised

    made = bvh_text(ROOT / "examples" / "clips" / "07_01.bvh", raised("LeftArm", "RightArm", 90.0))
    assert (ROOT / "examples" / "arms_out" / "arms_out.bvh").read_text() == made


@pytest.fixture(scope="module")
def framed(solved):
    """arms_out as built, frame and stand included, at SAMPLES crank angles: (mechanism, instances, meshes, plan)."""
    import math

    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.frame import apply_frame
    from solver.kinematics import simulate

    poses = simulate(solved, 2 * math.pi * np.arange(SAMPLES) / SAMPLES)
    inst = part_instances(solved, Fabrication(), poses)
    return apply_frame(solved, Fabrication(), inst, part_manifolds(inst), poses)


def test_each_arm_plate_stands_on_two_posts_from_the_base(framed):
    from solver.mechanism import BasePlate, RubberFoot, TieRod

    mech, inst, mans, plan = framed
    assert plan.status == "joined" and set(plan.posts) == {"left_arm", "right_arm"} and not plan.unjoined
    (base,) = mech.parts_of(BasePlate)
    corner = np.asarray(base.corner_mm, dtype=float)
    holes = {(round(x, 6), round(y, 6)) for x, y, _ in base.holes_mm}
    for g in plan.posts:
        posts = [r for r in mech.parts_of(TieRod) if r.plates[0] == f"{g}/body_plate" and r.plates[-1] == base.id]
        assert len(posts) == 2
        a, b = (np.asarray(r.start_mm, dtype=float) for r in posts)
        assert np.linalg.norm(a[:2] - b[:2]) >= 50.0  # two bearing points well apart
        plate_z = mech.limb(g).origin_mm[2]
        for r in posts:
            assert r.axis == pytest.approx((0.0, 0.0, 1.0))
            start = np.asarray(r.start_mm, dtype=float)
            # From below the base to above the plate, clamped on all four faces.
            assert start[2] < corner[2] and start[2] + r.length_mm > plate_z + mech.sheet.thickness_mm
            assert len(r.faces_mm) == 2 * len(r.plates)  # a washer and nut on each face of each plate
            rel = start - corner
            assert (round(rel[0], 6), round(rel[1], 6)) in holes  # the base has its hole
    (feet,) = mech.parts_of(RubberFoot)
    nuts = [f for f in mech.parts if f.id.endswith("_post_1/nuts")]
    assert nuts and feet.height_mm > nuts[0].thickness_mm + 0.8  # the base stands on its feet, not on the nuts


def test_the_framed_arms_out_is_clear_and_a_post_without_its_base_hole_is_caught(framed):
    from cadgen.cad import frame_instances
    from cadgen.collide import part_manifolds
    from solver.mechanism import BasePlate

    mech, inst, mans, _ = framed
    rep = check_collisions(mech, Fabrication(), SAMPLES, instances=inst, manifolds=mans)
    assert rep.ok, ([(c.a, c.b) for c in rep.collisions], rep.unsupported, rep.unheld)
    posts = {f["a"] for f in rep.fits if f["kind"] == "frame" and f["b"] == "frame/base"}
    assert len(posts) == 4  # every post is a verified fit in the base, not a skipped pair
    # Planted: the base cut without the posts' holes.
    (base,) = mech.parts_of(BasePlate)
    bad = mech.replace_part(dataclasses.replace(base, holes_mm=None))
    fresh = {i.id: i for i in frame_instances(bad, Fabrication(), SAMPLES) if i.id == base.id}
    pairs = [(fresh.get(i.id, i), None if i.id in fresh else m) for i, m in zip(inst, mans)]
    new = part_manifolds([i for i, m in pairs if m is None])
    it = iter(new)
    mans2 = [m if m is not None else next(it) for _, m in pairs]
    hit = check_collisions(bad, Fabrication(), SAMPLES, instances=[i for i, _ in pairs], manifolds=mans2)
    assert {frozenset((c.a, c.b)) for c in hit.collisions} >= {frozenset((p, base.id)) for p in posts}


def test_a_bracket_on_the_posts_holds_each_mitre_output_axle(framed):
    import math

    from cadgen.cad import frame_profiles, profile_solid
    from cadgen.collide import part_manifolds
    from solver.mechanism import BearingPlate, TieRod

    mech, inst, mans, _ = framed
    T = mech.sheet.thickness_mm
    rep = check_collisions(mech, Fabrication(), SAMPLES, instances=inst, manifolds=mans)
    bearing = {(f["a"], f["b"]) for f in rep.fits if f["kind"] == "bearing"}
    for lb in _arms(mech):
        bevel = mech.part(f"{lb.name}/drive/bevel_pair")
        bracket = mech.part(f"{lb.name}/mitre_bracket")
        assert isinstance(bracket, BearingPlate) and bracket.crank is False and bracket.axles[0] == bevel.axle
        # Just above the output gear, on both posts, and far enough below the body plate (the axle's other
        # bearing) to hold the axle in line.
        r = CAT.get(bevel.catalog_id).pitch_diameter_mm / 2
        assert bracket.z_mm[0] > bevel.shaft_z_mm + r + CAT.get(bevel.catalog_id).hub_length_mm  # past the hub
        assert -bracket.z_mm[1] >= 15.0
        posts = [r_ for r_ in mech.parts_of(TieRod) if bracket.id in r_.plates]
        assert len(posts) == 2 and all(p.plates[0] == f"{lb.name}/body_plate" for p in posts)
        assert len(posts[0].faces_mm) == 6
        assert (bevel.axle, bracket.id) in bearing  # a verified fit, its ring of wood measured
    # Held along its length: the gear's hub and a washer under the bracket, a collar on it.
    assert not rep.unheld, rep.unheld
    keep = [k for k, i in enumerate(inst) if not i.id.endswith("mitre_bracket/collar")]
    loose = check_collisions(mech.replace(parts=tuple(p for p in mech.parts if not p.id.endswith("mitre_bracket/collar"))),
                             Fabrication(), SAMPLES, instances=[inst[k] for k in keep], manifolds=[mans[k] for k in keep])
    assert {u["axle"] for u in loose.unheld} == {f"{lb.name}/drive/axle" for lb in _arms(mech)}
    # Planted: brackets cut without the output axle's hole (their outline and the posts' holes as they are).
    profiles = frame_profiles(mech, Fabrication())
    inst2, mans2 = list(inst), list(mans)
    for k, i in enumerate(inst):
        if i.id.endswith("mitre_bracket"):
            x, y = mech.part(mech.part(i.id).axles[0]).position_mm
            prof = profiles[i.id]
            holes = tuple(h for h in prof.holes if math.hypot(h.x - x, h.y - y) > 1e-6)
            assert len(holes) == len(prof.holes) - 1
            solid = profile_solid(dataclasses.replace(prof, holes=holes), T, 0.0, Fabrication().clearance_mm)
            inst2[k] = dataclasses.replace(i, solid=solid)
            mans2[k] = part_manifolds([inst2[k]])[0]
    hit = check_collisions(mech, Fabrication(), SAMPLES, instances=inst2, manifolds=mans2)
    pairs_hit = {frozenset((c.a, c.b)) for c in hit.collisions}
    for lb in _arms(mech):
        assert frozenset((f"{lb.name}/drive/axle", f"{lb.name}/mitre_bracket")) in pairs_hit


def test_each_arm_root_axle_has_a_second_bearing_on_the_posts(framed):
    """A transverse arm's root axles (gear D above its plate, pulleys below) reach down to a second plate on
    the arm's posts: here the mitre bracket itself (no room for another plate between it and the stack), so
    no axle of the machine turns in one short bearing. Planted: the bracket made to carry its output axle
    only leaves the arm's axle D and joint pivot tilting."""
    from cadgen.collide import fits, unsupported_axles

    mech, inst, mans, plan = framed
    assert not plan.single, plan.single
    assert unsupported_axles(mech, fits(mech, inst)) == []
    for lb in _arms(mech):
        bracket = mech.part(f"{lb.name}/mitre_bracket")
        assert {f"{lb.name}/m1/axle_D", f"{lb.name}/m1/pivot_J"} <= set(bracket.axles[1:])
    bracket = mech.part("left_arm/mitre_bracket")
    bare = mech.replace_part(dataclasses.replace(bracket, axles=bracket.axles[:1]))
    tilt = {u["axle"] for u in unsupported_axles(bare, fits(bare, inst))}
    assert tilt == {"left_arm/m1/axle_D", "left_arm/m1/pivot_J"}, tilt
