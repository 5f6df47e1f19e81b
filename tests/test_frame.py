"""The frame and stand: the walker's body plates on tie rods, standing on a base, checked on the solids.

The framed walker (``framed_walker`` in conftest) is made as ``cadgen build`` makes it. The good frame must
pass the assembly check with its contacts as fits; a rod in a moving part's way, a plate without its rod
holes and a base shifted off the feet's tabs must each fail it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import CHECK_SAMPLES, FRAMED_SAMPLES

from cadgen.cad import Fabrication, frame_profiles, profile_solid
from cadgen.collide import RING_MIN_SHARE, _manifold, check_collisions
from cadgen.frame import FLOOR_GAP_MM
from solver.mechanism import Axle, BasePlate, BearingPlate, Nut, TieRod, Washer


def _check(mech, inst, mans):
    return check_collisions(mech, Fabrication(), FRAMED_SAMPLES, instances=inst, manifolds=mans)


def _world_points(inst, man) -> np.ndarray:
    """Every vertex of a part at every sampled angle, in body axes."""
    v = np.asarray(man.to_mesh().vert_properties, dtype=float)[:, :3]
    return np.concatenate([v @ m[:3, :3].T + m[:3, 3] for m in inst.matrices])


@pytest.fixture(scope="module")
def good(framed_walker):
    mech, inst, mans, _ = framed_walker
    return _check(mech, inst, mans)


def test_every_parallel_body_plate_is_on_two_tie_rods_and_the_frame_stands(framed_walker, good):
    mech, inst, mans, plan = framed_walker
    assert plan.status == "joined", plan
    rods = list(mech.parts_of(TieRod))
    assert len(rods) == 2
    body = {f"{lb.name}/body_plate" for lb in mech.limbs}
    bearing = {b.id for b in mech.parts_of(BearingPlate)}
    assert all(set(r.plates) == body | bearing for r in rods)
    # Two faces per plate, a washer and a nut on each, but for the faces where two plates lie together.
    together = sum(1 for b in mech.parts_of(BearingPlate) if b.against) // 2
    for r in rods:
        assert len(r.faces_mm) == 2 * len(r.plates) - 2 * together
        for kind in (Nut, Washer):
            f = next(p for p in mech.parts_of(kind) if p.rod == r.id)
            assert f.quantity == len(r.faces_mm)
    assert good.ok, (good.collisions[:3], good.unsupported[:3])
    fits = {frozenset((f["a"], f["b"])): f for f in good.fits}
    for r in rods:
        for plate in r.plates:
            f = fits[frozenset((r.id, plate))]
            assert f["kind"] == "frame" and f["support"] > 0.95  # wood all round the rod in every plate
    base = next(mech.parts_of(BasePlate))
    assert len(base.feet) == 2
    assert sum(f["kind"] == "tab" for f in good.fits) == 2
    # The base is below everything that moves by at least the floor gap (planned on 6x these angles: the
    # lowest point among these may be a little higher), and not far below.
    by_id = {i.id: (i, m) for i, m in zip(inst, mans)}
    top = float(base.corner_mm[2]) + float(mech.sheet.thickness_mm)
    lowest = min(float(_world_points(i, m)[:, 2].min()) for i, m in by_id.values()
                 if i.kind not in ("base_plate", "body_plate"))
    assert FLOOR_GAP_MM - 0.01 <= lowest - top < FLOOR_GAP_MM + 15.0
    # The feet stand on it: every foot plate reaches down to the base's top (its tabs into it).
    for limb in base.feet:
        i, m = by_id[f"{limb}/body_plate"]
        assert float(_world_points(i, m)[:, 2].min()) < top - 1.0


def test_a_standing_plate_stands_on_a_strut_not_on_the_hull_of_plate_and_foot(framed_walker, monkeypatch):
    """The outer body plates reach the base on a strut: just above the foot the plate is at most the foot's
    width (it was the whole hull: the width of the plate from the shoulders to the table, hiding the legs), and
    where it meets the plate at least ``fabrication.strut_mm``; the plate round its holes is all there, its tabs
    in the base. A narrower strut set is narrower."""
    from cadgen.frame import FOOT_HEIGHT_MM, FOOT_WIDTH_MM
    from cadgen.profiles import contour_area, contour_points
    from solver.geometry import convex_hull

    mech, inst, mans, _ = framed_walker
    base = next(mech.parts_of(BasePlate))
    STRUT_MM = Fabrication().strut_mm
    top = float(base.corner_mm[2]) + float(mech.sheet.thickness_mm)
    by_id = {i.id: (i, m) for i, m in zip(inst, mans)}
    quarter: dict[tuple[str, float], float] = {}
    for limb, strut in [(g, STRUT_MM) for g in base.feet] + [(base.feet[0], 30.0)]:
        profiles = frame_profiles(mech, Fabrication(strut_mm=strut))
        pid = f"{limb}/body_plate"
        outline = contour_points(profiles[pid].outer, 1.0)
        hull = convex_hull(outline)
        assert abs(contour_area(profiles[pid].outer)) < 0.75 * abs(contour_area([(x, y, 0.0) for x, y in hull]))
        # Widths along the base's x, read off the outline as placed (a point every 0.25 mm) in horizontal slices.
        ring = np.vstack([outline, outline[:1]])
        dense = np.vstack([a + t * (b - a) for a, b in zip(ring[:-1], ring[1:])
                           for t in np.linspace(0.0, 1.0, max(2, int(np.hypot(*(b - a)) / 0.25)), endpoint=False)])
        m = np.asarray(by_id[pid][0].matrices[0])
        w = np.column_stack([dense, np.zeros(len(dense))]) @ m[:3, :3].T + m[:3, 3]
        ex = np.asarray(base.x_dir, dtype=float)

        def width(z0: float, z1: float) -> float:
            sl = w[(w[:, 2] > z0) & (w[:, 2] < z1)] @ ex
            return float(sl.max() - sl.min())

        assert width(top + FOOT_HEIGHT_MM + 2.0, top + FOOT_HEIGHT_MM + 12.0) <= FOOT_WIDTH_MM + 0.5
        assert width(top - 1.0, top + 1.0) == pytest.approx(FOOT_WIDTH_MM, abs=0.5)
        zs = w[:, 2]
        # A quarter of the way up, the strut: no wider than the foot, at least STRUT_MM.
        mid = top + 0.25 * (float(zs.max()) - top)
        quarter[limb, strut] = width(mid - 1.0, mid + 1.0)
        assert strut - 0.5 <= quarter[limb, strut] <= FOOT_WIDTH_MM + 0.5
        assert width(float(zs.max()) - 40.0, float(zs.max()) - 20.0) > FOOT_WIDTH_MM  # the plate up top is wider
    assert quarter[base.feet[0], 30.0] < quarter[base.feet[0], STRUT_MM] - 3.0, quarter  # it tapers to it
    # Planted: no strut (the hull of plate and foot, as before): the area test fails.
    import cadgen.cad

    monkeypatch.setattr(cadgen.cad, "_strut_outline", lambda *a, **k: None)
    hulled = frame_profiles(mech, Fabrication())
    for limb in base.feet:
        outer = hulled[f"{limb}/body_plate"].outer
        hull = convex_hull(contour_points(outer, 1.0))
        assert abs(contour_area(outer)) > 0.95 * abs(contour_area([(x, y, 0.0) for x, y in hull]))


def test_the_figure_stands_on_its_base(framed_walker):
    from cadgen.statics import statics

    mech, inst, mans, _ = framed_walker
    stat = statics(mech, inst, mans, mech.sheet.material, None)
    base = next(mech.parts_of(BasePlate))
    x0, y0 = float(base.corner_mm[0]), float(base.corner_mm[1])
    x1, y1 = x0 + float(base.size_mm[0]), y0 + float(base.size_mm[1])
    com = np.asarray(stat.com_mm)
    assert com.ndim == 2
    assert (com[:, 0] > x0).all() and (com[:, 0] < x1).all() and (com[:, 1] > y0).all() and (com[:, 1] < y1).all()


def test_a_tie_rod_in_a_moving_parts_way_fails(framed_walker):
    mech, inst, mans, _ = framed_walker
    # Move rod 1 (with its nuts and washers) onto the left leg's drive pulley axle's line.
    pulley = next(i for i in inst if i.id == "left_leg/drive/pulley")
    target = pulley.matrices[0][:3, 3]
    rod = next(i for i in inst if i.id == "frame/rod_1")
    shift = np.zeros((4, 4))
    d = target - rod.matrices[0][:3, 3]
    axis = rod.matrices[0][:3, 2]
    shift[:3, 3] = d - (d @ axis) * axis
    moved = [dataclasses.replace(i, matrices=i.matrices + shift) if i.id.startswith("frame/rod_1") else i
             for i in inst]
    rep = _check(mech, moved, mans)
    assert not rep.ok
    assert any("frame/rod_1" in (c.a, c.b) or "frame/rod_1" in c.a + c.b for c in rep.collisions)


def test_a_body_plate_without_its_rod_holes_fails(framed_walker):
    mech, inst, mans, _ = framed_walker
    pid = "right_leg/body_plate"
    # The plate as built, its outline reaching the rods, but the two rod holes not cut.
    full = frame_profiles(mech, Fabrication())[pid]
    rod_d = {float(r.diameter_mm) for r in mech.parts_of(TieRod)}
    prof = dataclasses.replace(full, holes=tuple(h for h in full.holes if h.d not in rod_d))
    assert len(prof.holes) == len(full.holes) - 2
    solid = profile_solid(prof, float(mech.sheet.thickness_mm), 0.0, Fabrication().clearance_mm)
    k = next(n for n, i in enumerate(inst) if i.id == pid)
    inst2 = list(inst)
    inst2[k] = dataclasses.replace(inst[k], solid=solid)
    mans2 = list(mans)
    mans2[k] = _manifold(solid)
    rep = _check(mech, inst2, mans2)
    assert not rep.ok
    assert {frozenset((c.a, c.b)) for c in rep.collisions} >= {frozenset(("frame/rod_1", pid))}


def test_a_base_off_the_feet_fails(framed_walker):
    mech, inst, mans, _ = framed_walker
    shift = np.zeros((4, 4))
    shift[0, 3] = 6.0  # the slots 6 mm along: the tabs are 10 mm wide
    moved = [dataclasses.replace(i, matrices=i.matrices + shift) if i.id == "frame/base" else i for i in inst]
    rep = _check(mech, moved, mans)
    assert not rep.ok
    assert any("frame/base" in (c.a, c.b) for c in rep.collisions)


def test_body_axles_turn_in_two_plates_at_least_15_mm_apart(framed_walker, good):
    mech, inst, mans, plan = framed_walker
    assert len(list(mech.parts_of(BearingPlate))) == len(mech.limbs)
    mesh = {i.id: m for i, m in zip(inst, mans)}
    assert len(plan.bearings) >= 2 * len(mech.limbs)  # each limb's root gear axle and its joint's
    by_id = {i.id: i for i in inst}
    fits = {frozenset((f["a"], f["b"])): f for f in good.fits}
    for b in mech.parts_of(BearingPlate):
        for aid in b.axles:
            ax = mech.part(aid)
            assert isinstance(ax, Axle) and aid in plan.bearings
            holders = [f"{ax.limb}/body_plate", b.id]
            for h in holders:
                f = fits[frozenset((aid, h))]
                # A laminated plate's axle ends inside it (5/6 of its thickness): above the check's minimum.
                assert f["kind"] == "bearing" and f["support"] >= RING_MIN_SHARE, (aid, h)
            # The two bearing points apart along the axle: the plates' mid-planes, read off the solids.
            axis = by_id[aid].matrices[0][:3, 2]
            mids = []
            for h in holders:
                s_ = _world_points(by_id[h], mesh[h]) @ axis
                mids.append((s_.min() + s_.max()) / 2)
            assert abs(mids[0] - mids[1]) >= 15.0, (aid, mids)
    body = {ax.id for ax in mech.parts_of(Axle) if ax.limb and ax.carrier == "body"}
    assert set(plan.single) | (set(plan.bushed) & body) == body - set(plan.bearings)


def test_a_body_axle_no_bearing_plate_reaches_turns_in_a_bushing(framed_walker, good):
    """The root crank axles (gear A and crank B on them) reach no bearing plate past the pulleys and belts:
    each gets a sleeve of tube stock glued into its body plate, standing out of the face on its free end's side,
    its collar against the sleeve's end; the plate's hole is cut to the sleeve's outside. Read back off the
    solids: the sleeve fills the plate's hole (a bond fit, no overlap), the rod passes through it, and the
    axle bears along the whole sleeve, at least twice the plate's thickness."""
    from solver.mechanism import Collar, Spacer

    mech, inst, mans, plan = framed_walker
    T = float(mech.sheet.thickness_mm)
    assert plan.bushed and not plan.single and good.ok
    on_body = {aid for aid in plan.bushed if mech.part(aid).carrier == "body"}
    assert on_body == {f"{lb.name}/m1/axle_A" for lb in mech.limbs}
    by_id = {i.id: (i, m) for i, m in zip(inst, mans)}
    fits = {frozenset((f["a"], f["b"])): f for f in good.fits}
    for aid in on_body:
        ax = mech.part(aid)
        bush = next(q for q in mech.on_axle(aid) if isinstance(q, Spacer) and q.in_plate)
        plate = f"{ax.limb}/body_plate"
        assert bush.in_plate == plate and bush.catalog_id.startswith("TUBE-")
        lo, hi = bush.z_mm
        assert lo <= 0.0 + 1e-9 and hi >= T - 1e-9 and hi - lo >= 2 * T  # through the plate and out of it
        collar = next(q for q in mech.on_axle(aid) if isinstance(q, Collar) and q.z_mm[1] <= lo + 1e-9)
        assert collar.z_mm[1] == pytest.approx(lo) and ax.z_mm[0] <= collar.z_mm[0] + 1e-9
        assert fits[frozenset((bush.id, plate))]["kind"] == "bond"
        assert fits[frozenset((aid, plate))]["kind"] == "through" and fits[frozenset((aid, bush.id))]["kind"] == "free"
        assert not any({c.a, c.b} & {bush.id} for c in good.collisions)
        # The sleeve's solid: its length along the axle is the bearing length.
        i, m = by_id[bush.id]
        s_ = _world_points(i, m) @ i.matrices[0][:3, 2]
        assert s_.max() - s_.min() == pytest.approx(hi - lo, abs=0.05)


def test_a_bushing_in_a_plate_cut_for_the_bare_rod_fails(framed_walker):
    """The planted defect: the body plate cut with the rod's hole, not the bushing's (the sleeve kept), makes
    the sleeve and the plate overlap, and the check names the pair."""
    from cadgen.cad import frame_instances
    from cadgen.collide import part_manifolds
    from solver.mechanism import Spacer

    mech, inst, mans, plan = framed_walker
    aid = plan.bushed[0]
    bush = next(q for q in mech.on_axle(aid) if isinstance(q, Spacer) and q.in_plate)
    bad = mech.replace_part(dataclasses.replace(bush, in_plate=None))
    plate = f"{bush.limb}/body_plate"
    fresh = [i for i in frame_instances(bad, Fabrication(), FRAMED_SAMPLES) if i.id == plate]
    inst2 = [fresh[0] if i.id == plate else i for i in inst]
    mans2 = [part_manifolds(fresh)[0] if i.id == plate else m for i, m in zip(inst, mans)]
    rep = _check(mech, inst2, mans2)
    assert not rep.ok and any({c.a, c.b} == {bush.id, plate} for c in rep.collisions), rep.state


def test_planning_a_framed_mechanism_again_gives_the_same_frame(framed_walker_24):
    # `cadgen build outputs/x/mechanism.json` plans the frame of a mechanism that already has one: its old
    # frame must neither stay as an obstacle nor move the bearing plates (the lengthened axles).
    from conftest import CHECK_SAMPLES

    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.frame import apply_frame
    from solver.kinematics import simulate

    mech, inst, _, plan = framed_walker_24
    poses = simulate(mech, 2 * np.pi * np.arange(CHECK_SAMPLES) / CHECK_SAMPLES)
    again = part_instances(mech, Fabrication(), poses)
    mech2, inst2, _, plan2 = apply_frame(mech, Fabrication(), again, part_manifolds(again), poses)
    assert (plan2.status, plan2.bearings, plan2.feet) == (plan.status, plan.bearings, plan.feet)
    assert sorted(i.id for i in inst2) == sorted(i.id for i in inst)
    for b2 in mech2.parts_of(BearingPlate):
        assert b2.z_mm == pytest.approx(mech.part(b2.id).z_mm, abs=1e-6)
    for r2 in mech2.parts_of(TieRod):
        assert np.linalg.norm(np.subtract(r2.start_mm, mech.part(r2.id).start_mm)) < 5.0


def test_the_figure_has_a_head_on_top(framed_walker, good):
    """The legs' bearing plates, one laminate at the midline, grow a spine and a head over the hips, a neck
    above every other plate of the frame; cut as one outline with the plate, and checked like it (clear)."""
    from cadgen.frame import HEAD_OF_TORSO, NECK_OF_TORSO

    mech, inst, mans, _ = framed_walker
    assert good.ok
    heads = {b.id: b.head_mm for b in mech.parts_of(BearingPlate) if b.head_mm is not None}
    assert set(heads) == {"left_leg/bearing_plate", "right_leg/bearing_plate"}
    hip = np.mean([mech.limb(g).origin_mm[2] for g in ("left_leg", "right_leg")])
    shoulder = np.mean([mech.limb(g).origin_mm[2] for g in ("left_arm", "right_arm")])
    d = heads["left_leg/bearing_plate"][4]
    assert d == pytest.approx(HEAD_OF_TORSO * (shoulder - hip))
    by_id = {i.id: (i, m) for i, m in zip(inst, mans)}
    tops = {i.id: float(_world_points(i, m)[:, 2].max()) for i, m in zip(inst, mans)}
    others = max(z for pid, z in tops.items() if pid not in heads and by_id[pid][0].kind in ("body_plate",
                                                                                             "bearing_plate"))
    for pid in heads:
        # The solid reaches the head's crown: the head is in the cut outline, a neck above the rest.
        assert tops[pid] >= others + NECK_OF_TORSO * (shoulder - hip) + d - 1.0
        assert by_id[pid][0].kind == "bearing_plate"


def test_a_head_in_a_moving_parts_way_is_not_grown():
    """The planner keeps the head off any part moving in the midline layer: with that layer's distance field
    planted full of parts, there is no head, and a note says why."""
    import math

    from cadgen.frame import _Raster, _plan_head
    from cadgen.mechfile import load_mechanism
    from conftest import ROOT

    mech = load_mechanism(ROOT / "tests" / "data" / "mechanisms" / "walker.json")
    plates, free_of = {}, {}
    bearings = []
    for g, other in (("left_leg", "right_leg"), ("right_leg", "left_leg")):
        pid = f"{g}/bearing_plate"
        bearings.append(BearingPlate(id=pid, limb=g, module=None, carrier="body", z_mm=(-10.0, -7.0), axles=(),
                                     against=f"{other}/bearing_plate"))
        plates[pid] = (np.array([[-60.0, -20.0], [0.0, -20.0], [0.0, 20.0], [-60.0, 20.0]]), -3.0, 3.0)
    ras = _Raster(np.array([-300.0, -300.0]), np.array([300.0, 300.0]))
    ea, axis = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    from parts_catalog import load_catalog

    cat = load_catalog()
    clear = {pid: np.full(ras.shape, math.inf) for pid in plates}
    heads, why = _plan_head(mech, bearings, plates, clear, ras, 1.0, ea, axis, [], cat)
    assert set(heads) == set(plates) and why is None
    blocked = {pid: np.zeros(ras.shape) for pid in plates}
    heads, why = _plan_head(mech, bearings, plates, blocked, ras, 1.0, ea, axis, [], cat)
    assert heads == {} and "would meet a part" in why


def test_every_part_of_the_walker_is_held_to_the_stand_and_a_loose_one_is_caught(framed_walker):
    """Every solid hangs on the base through a chain of fits (shafts in holes, pins, bonds, clamps, threads,
    tabs). Planted: the crank-bar axle taken out of one leg leaves its gear A (held only by its mesh with D,
    which holds nothing) and its collars and washers loose (the crank bar still hangs on its coupler's pin); the
    stand taken away leaves everything loose."""
    from cadgen.collide import STAND, fits, loose_parts

    mech, inst, _, _ = framed_walker
    assert loose_parts(inst, fits(mech, inst)) == []
    gone = "left_leg/m1/axle_A"
    bare = mech.replace(parts=tuple(p for p in mech.parts if p.id != gone))
    left = [i for i in inst if i.id != gone]
    loose = loose_parts(left, fits(bare, left))
    assert {"left_leg/m1/A", "left_leg/m1/axle_A/collar_top"} <= set(loose), loose
    assert all(pid.startswith("left_leg/") for pid in loose), loose
    no_stand = [i for i in inst if i.id != STAND]
    assert len(loose_parts(no_stand, fits(mech, no_stand))) == len(no_stand)


def test_every_still_plate_of_the_walker_is_fixed_and_one_hung_on_the_crank_shaft_is_caught(framed_walker):
    """The stand fixes every still plate: in its slots (the outer body plates' tabs) or on two fixed shafts on
    different axes (the tie rods). Planted: the tie rods taken out, the legs' body and bearing plates hang on the
    crank shaft and the legs' own axles (which only they carry) and could swing about it; the loose-part check,
    which follows contacts, passes them. A plate on two shafts of one axis is hung on one."""
    from cadgen.collide import fits, loose_parts, wobbly_parts

    mech, inst, _, _ = framed_walker
    fl = fits(mech, inst)
    assert wobbly_parts(inst, fl) == []
    rods = {i.id for i in inst if i.kind == "tie_rod"}
    assert len(rods) >= 2
    left = [i for i in inst if i.id not in rods]
    kept = [f for f in fl if f.a not in rods and f.b not in rods]
    legs = {f"{g}/{k}" for g in ("left_leg", "right_leg") for k in ("body_plate", "bearing_plate")}
    assert set(wobbly_parts(left, kept)) == legs
    assert not set(loose_parts(left, kept)) & legs  # reached through the crank shaft: not loose, but not fixed
    # The tie rods moved onto the crank shaft's axis: three shafts through each leg plate, one axis, one swing.
    shaft = next(i for i in inst if i.id == "crank/shaft").matrices
    one_axis = [dataclasses.replace(i, matrices=shaft) if i.id in rods else i for i in inst]
    assert set(wobbly_parts(one_axis, fl)) == legs


def test_every_walker_axle_has_two_bearings_or_a_bushing_and_one_without_tilts(framed_walker):
    """No axle of the walker turns in one 3 mm plate alone: its bearings' outer faces at least 15 mm apart
    (a body plate and a bearing plate) or a bushing glued into the plate that carries it (the crank-bar axles
    on the body, every axle on a link plate). Planted: a link-plate axle's bushing made a plain sleeve again
    (not glued in) and a leg's axle D taken off its bearing plate are each reported as tilting."""
    from cadgen.collide import fits, unsupported_axles
    from solver.mechanism import Axle, BearingPlate, Spacer

    mech, inst, _, plan = framed_walker
    assert not plan.single, plan.single
    assert unsupported_axles(mech, fits(mech, inst)) == []
    on_links = [ax for ax in mech.parts_of(Axle) if ax.limb and ax.carrier not in ("body",)]
    assert on_links and all(any(isinstance(q, Spacer) and q.in_plate == f"{ax.carrier}/plate"
                                for q in mech.on_axle(ax.id)) for ax in on_links), [a.id for a in on_links]
    ax = on_links[0]
    bush = next(q for q in mech.on_axle(ax.id) if isinstance(q, Spacer) and q.in_plate)
    loose = mech.replace_part(dataclasses.replace(bush, in_plate=None))
    assert [u["axle"] for u in unsupported_axles(loose, fits(loose, inst))] == [ax.id]
    # A bushing too short to hold its rod upright: the plate and a washer's thickness, 4 mm (1.4 deg of lean in
    # a tube 0.1 mm over the rod); the walker's are 6 and 8 mm.
    z0 = float(bush.z_mm[0])
    short = mech.replace_part(dataclasses.replace(bush, z_mm=(z0, z0 + 4.0)))
    rows = unsupported_axles(short, fits(short, inst))
    assert [u["axle"] for u in rows] == [ax.id] and rows[0]["tilt_deg"] > 1.0, rows
    plate = mech.part("left_leg/bearing_plate")
    assert isinstance(plate, BearingPlate) and "left_leg/m1/axle_D" in plate.axles
    off = mech.replace_part(dataclasses.replace(plate, axles=tuple(a for a in plate.axles if a != "left_leg/m1/axle_D")))
    assert [u["axle"] for u in unsupported_axles(off, fits(off, inst))] == ["left_leg/m1/axle_D"]


def test_a_link_plate_bushing_is_real_and_a_plate_cut_for_the_bare_rod_fails(framed_walker, good):
    """An axle on a moving link plate turns in a sleeve glued into the plate (its hole cut to the sleeve's
    outside): read back as fits (sleeve in plate: bond; rod through plate: through; rod in sleeve: free) with
    no overlap. Planted: the link plate cut for the bare rod, the sleeve kept, overlaps it."""
    from cadgen.cad import plate_instances
    from cadgen.collide import part_manifolds
    from solver.kinematics import simulate
    from solver.mechanism import Spacer

    mech, inst, mans, plan = framed_walker
    fits = {frozenset((f["a"], f["b"])): f["kind"] for f in good.fits}
    on_links = [a for a in plan.bushed if mech.part(a).carrier != "body"]
    assert len(on_links) >= 2 * len(mech.limbs), on_links
    aid = on_links[0]
    ax = mech.part(aid)
    bush = next(q for q in mech.on_axle(aid) if isinstance(q, Spacer) and q.in_plate)
    plate = f"{ax.carrier}/plate"
    assert bush.in_plate == plate
    assert fits[frozenset((bush.id, plate))] == "bond" and fits[frozenset((aid, plate))] == "through"
    assert fits[frozenset((aid, bush.id))] == "free"
    assert not any({c.a, c.b} & {bush.id} for c in good.collisions)
    bad = mech.replace_part(dataclasses.replace(bush, in_plate=None))
    angles = np.linspace(0, 2 * np.pi, CHECK_SAMPLES, endpoint=False)[::CHECK_SAMPLES // FRAMED_SAMPLES]
    fresh = plate_instances(bad, Fabrication(), simulate(bad, angles), {plate})
    swap = {i.id: (i, m) for i, m in zip(fresh, part_manifolds(fresh))}
    pairs = [swap.get(i.id, (i, m)) for i, m in zip(inst, mans)]
    hit = check_collisions(bad, Fabrication(), FRAMED_SAMPLES, instances=[i for i, _ in pairs],
                           manifolds=[m for _, m in pairs])
    assert frozenset((bush.id, plate)) in {frozenset((c.a, c.b)) for c in hit.collisions}


def test_with_no_room_for_tie_rods_every_body_plate_stands_on_the_base(walker_solution, monkeypatch):
    """Where the tie rods find no room (planted: rods asked to be a kilometre apart), nothing joins the body
    plates: each that can reach the floor stands on it, not only the outermost two, and none is left hung on
    the crank shaft. Planted on top: the legs' tabs taken out of their fits leaves their plates hung."""
    import math

    import cadgen.frame
    from cadgen.cad import part_instances
    from cadgen.collide import fits, loose_parts, part_manifolds, wobbly_parts
    from solver.kinematics import simulate

    monkeypatch.setattr(cadgen.frame, "ROD_SPACING_MM", 1e6)
    mech, fab = walker_solution.mechanism, Fabrication()
    poses = simulate(mech, 2 * math.pi * np.arange(6) / 6)
    inst = part_instances(mech, fab, poses)
    framed, inst, _, plan = cadgen.frame.apply_frame(mech, fab, inst, part_manifolds(inst), poses)
    assert plan.status == "partial" and plan.rods == () and not list(framed.parts_of(TieRod))
    assert set(plan.feet) == {lb.name for lb in framed.limbs}, plan
    fl = fits(framed, inst)
    assert wobbly_parts(inst, fl) == [] and loose_parts(inst, fl) == []
    legs = {"left_leg/body_plate", "right_leg/body_plate"}
    untabbed = [f for f in fl if not (f.kind == "tab" and {f.a, f.b} & legs)]
    assert set(wobbly_parts(inst, untabbed)) == legs


def test_a_single_plate_axle_s_bushing_is_long_enough_or_a_ball_bearing(walker_solution):
    """On the stack's side of a link plate the sleeve replacing the spacer washer is plate and washer long
    (4 mm: the rod could lean 1.4 deg); it also stands out of the free face where that has room, or else a ball
    bearing is glued into the plate instead; with no bearing in the catalogue there is no bushing (and the check
    reports the axle as tilting)."""
    import dataclasses

    from cadgen.frame import _inner_bushing
    from parts_catalog import load_catalog
    from solver.mechanism import Axle, LinkPlate, Spacer
    from solver.mechanism.build import MAX_BUSHING_TILT_DEG, bushing_tilt_deg

    mech = walker_solution.mechanism
    cat = load_catalog()
    fab = Fabrication()
    wall = fab.min_wall_mm + fab.clearance_mm / 2
    plates = {p.link: p for p in mech.parts_of(LinkPlate)}
    tried = 0
    for ax in mech.parts_of(Axle):
        lp = plates.get(ax.carrier)
        if lp is None:
            continue
        plate = (lp.id, float(lp.z_mm[0]), float(lp.z_mm[1]))
        washers = [q for q in mech.on_axle(ax.id) if isinstance(q, Spacer) and q.z_mm is not None
                   and (abs(q.z_mm[0] - plate[2]) < 1e-6 or abs(q.z_mm[1] - plate[1]) < 1e-6)]
        if not washers or any(q.z_mm[1] - q.z_mm[0] > 1.0 + 1e-6 for q in washers):
            continue  # a long sleeve between the plate and the stack is a long enough bushing already
        tried += 1
        lo = min(plate[1], *(q.z_mm[0] for q in washers))
        hi = max(plate[2], *(q.z_mm[1] for q in washers))

        def inside(z0, z1, r, own, lo=lo, hi=hi):
            """Room only in the plate's layer and its washers' gaps, none beyond."""
            return z0 >= lo - 1e-6 and z1 <= hi + 1e-6

        for room, kind in ((lambda *a: True, "tube"), (inside, "bearing")):
            got = _inner_bushing(mech, cat, ax, plate, room, wall)
            assert got is not None, ax.id
            (bush,) = got[1]
            rec = cat.get(bush.catalog_id)
            assert (type(rec).__name__ == "Bearing") == (kind == "bearing"), (ax.id, rec)
            length = bush.z_mm[1] - bush.z_mm[0]
            assert bushing_tilt_deg(rec, float(ax.diameter_mm), length) <= MAX_BUSHING_TILT_DEG
            if kind == "bearing":
                assert bush.outer_mm == rec.outer_diameter_mm and bush.in_plate == lp.id
        bare = dataclasses.replace(cat, bearings=())
        assert _inner_bushing(mech, bare, ax, plate, inside, wall) is None
    assert tried >= 4


def test_room_round_an_axle_counts_a_part_just_beyond_the_span_s_end(walker_solution):
    """The room a bushing's moved collar needs is checked in 3-D: a part in relative motion whose end lies
    less than the clearance beyond the collar's span along the axle (a brace's end under a rod's end, 0.95 mm:
    23_15 with its arms raised failed the check so) is in the way; 1.5 mm beyond it is not."""
    from types import SimpleNamespace

    from cadgen.frame import _Room

    mech = walker_solution.mechanism
    lb = mech.limb("left_leg")
    o, e1, e2, n = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2, lb.normal))
    k = 6
    at = o + 20.0 * e1 + 30.0 * e2
    mats = np.broadcast_to(np.eye(4), (k, 4, 4)).copy()
    mats[:, :3, 3] = at
    axle = SimpleNamespace(id="left_leg/m9/axle", kind="axle", limb="left_leg", axle="left_leg/m9/axle")
    # A rod's worth of points along the normal from -10 to 8.05, round the axle's own centre line, moving
    # (its placements differ from angle to angle) or still.
    ring = np.array([[2 * np.cos(t), 2 * np.sin(t)] for t in np.linspace(0, 2 * np.pi, 12, endpoint=False)])
    pts = np.array([at + x * e1 + y * e2 + z * n for x, y in ring for z in (-10.0, 8.05)])
    moving = mats.copy()
    moving[:, 0, 3] += np.linspace(0.0, 0.1, k)
    brace = SimpleNamespace(id="frame/brace", kind="tie_rod", limb=None, axle=None)
    room = _Room(mech, [(axle, mats, np.broadcast_to(at, (k, 1, 3))), (brace, moving, np.broadcast_to(pts, (k,) + pts.shape))],
                 "left_leg", 1.0)
    assert not room.clear(axle.id, 9.0, 14.0, 5.0, set())  # 0.95 mm beyond the brace's end
    assert room.clear(axle.id, 9.55, 14.0, 5.0, set())  # 1.5 mm beyond it
    assert not room.clear(axle.id, 7.0, 14.0, 5.0, set())  # overlapping it
