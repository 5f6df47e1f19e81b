"""Parts held on their axles: spacers between layers that turn against each other, a collar (or a set-screw
pulley, or glue on a keyed part) at each end of every module axle's stack, and the check that fails on each
defect planted in the walker as built (a collar left out, a spacer left out, a part face to face with one it
turns against, glue left off, an axle cut too short for its collar).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import FRAMED_SAMPLES

from cadgen.cad import Fabrication, axle_solid
from cadgen.collide import _manifold, check_collisions, unheld_axles
from parts_catalog import load_catalog
from solver.mechanism import Collar, CrankBar, Spacer, SpurGear

CAT = load_catalog()


@pytest.fixture(scope="module")
def built(framed_walker):
    mech, inst, mans, _ = framed_walker
    assert len(inst[0].matrices) == FRAMED_SAMPLES
    return mech, inst, mans


def _without(built, *ids):
    """The walker with these parts taken out of the model and the solids."""
    mech, inst, mans = built
    keep = [k for k, i in enumerate(inst) if i.id not in ids]
    return (mech.replace(parts=tuple(p for p in mech.parts if p.id not in ids)), [inst[k] for k in keep],
            [mans[k] for k in keep])


def test_every_module_axle_of_the_walker_is_held(built):
    mech, inst, mans = built
    assert unheld_axles(mech, inst, mans) == []
    rep = check_collisions(mech, Fabrication(), FRAMED_SAMPLES, instances=inst, manifolds=mans)
    assert rep.ok and rep.unheld == ()
    # Every collar and spacer is a solid on its axle, verified as a fit (a set screw, a free ring).
    fits = {frozenset((f["a"], f["b"])): f["kind"] for f in rep.fits}
    ids = {i.id for i in inst}
    for p in mech.parts:
        if isinstance(p, (Collar, Spacer)):
            assert p.id in ids
            assert fits[frozenset((p.axle, p.id))] == ("set_screw" if isinstance(p, Collar) else "free")


def test_the_layers_that_turn_against_each_other_are_a_washer_apart(built):
    """On every module axle, consecutive parts one layer gap apart have a spacer washer of that gap between."""
    mech, _, _ = built
    gap = next(f.length_mm for f in CAT.fasteners if f.kind == "spacer_washer")
    spacers = list(mech.parts_of(Spacer))
    washers = [p for p in spacers if getattr(CAT.get(p.catalog_id), "kind", "") == "spacer_washer"]
    assert washers and all(p.z_mm[1] - p.z_mm[0] == pytest.approx(gap) for p in washers)
    sleeves = [p for p in spacers if p not in washers]
    assert sleeves, "the walker's rockers stand off their pivots' plates on sleeves"
    for s in sleeves:
        tube = CAT.get(s.catalog_id)
        assert tube.profile == "tube" and s.diameter_mm < tube.bore_mm <= s.diameter_mm + 0.5
    # Gear D of every module sits a washer above the plate its axle stands in, and its crank bar B a washer
    # above gear A: nothing that turns rubs on the plate or on the gear it passes over.
    for g in mech.parts_of(SpurGear):
        on = [p for p in mech.on_axle(g.axle) if isinstance(p, Spacer) and p.z_mm[1] == pytest.approx(g.z_mm[0])]
        assert on, f"no washer under {g.id}"


def test_a_collar_left_out_fails(built):
    mech = built[0]
    collar = next(p for p in mech.parts_of(Collar) if p.id.endswith("collar_top"))
    bad = unheld_axles(*_without(built, collar.id))
    assert [u["axle"] for u in bad] == [collar.axle]
    assert "nothing holds its upper end" in bad[0]["why"]


def test_a_spacer_left_out_fails(built):
    mech = built[0]
    sleeve = next(p for p in mech.parts_of(Spacer) if "sleeve" in p.id)
    bad = unheld_axles(*_without(built, sleeve.id))
    assert [u["axle"] for u in bad] == [sleeve.axle] and "nothing fills" in bad[0]["why"]


def test_a_gear_face_to_face_with_its_plate_fails(built):
    """The washer under a gear D taken out and the gear moved down onto the plate: they turn against each
    other face to face."""
    mech = built[0]
    gear = mech.part("left_leg/m1/D")
    washer = next(p for p in mech.on_axle(gear.axle) if isinstance(p, Spacer)
                  and p.z_mm[1] == pytest.approx(gear.z_mm[0]))
    m2, inst2, mans2 = _without(built, washer.id)
    shift = np.asarray(mech.limb("left_leg").normal, dtype=float) * -(washer.z_mm[1] - washer.z_mm[0])
    moved = []
    for i in inst2:
        if i.id == gear.id:
            mats = i.matrices.copy()
            mats[:, :3, 3] += shift
            i = dataclasses.replace(i, matrices=mats)
        moved.append(i)
    bad = unheld_axles(m2, moved, mans2)
    assert [u["axle"] for u in bad] == [gear.axle]
    assert "face to face" in bad[0]["why"] and gear.id in bad[0]["why"]


def test_glue_holds_an_end_and_glue_left_off_fails(built):
    """A keyed part at an axle's end holds it when glued on (where a collar has no room): the crank bar's
    retaining washer taken out and the bar glued instead is held; the same without the glue is not."""
    mech = built[0]
    bar = next(p for p in mech.parts_of(CrankBar) if p.limb == "left_leg")
    stop = next(p for p in mech.parts_of(Collar) if p.axle == bar.axle and p.z_mm[0] >= bar.z_mm[1] - 1e-6)
    m2, inst2, mans2 = _without(built, stop.id)
    glued = m2.replace_part(dataclasses.replace(bar, glued=True))
    assert unheld_axles(glued, inst2, mans2) == []
    bad = unheld_axles(m2, inst2, mans2)
    assert [u["axle"] for u in bad] == [bar.axle] and "upper end" in bad[0]["why"]


def test_an_axle_cut_short_of_its_collar_fails(built):
    mech, inst, mans = built
    collar = next(p for p in mech.parts_of(Collar) if p.id.endswith("collar_top"))
    ax = mech.part(collar.axle)
    k = next(n for n, i in enumerate(inst) if i.id == ax.id)
    bb = inst[k].solid.bounding_box()
    short = axle_solid(float(ax.diameter_mm), float(bb.max.Z - bb.min.Z) - (collar.z_mm[1] - collar.z_mm[0]) / 2)
    if np.cross(*(np.asarray(v, dtype=float) for v in (mech.limb(ax.limb).e1, mech.limb(ax.limb).e2))) @ \
            np.asarray(mech.limb(ax.limb).normal, dtype=float) < 0:
        pytest.skip("a left-handed limb's axle is placed from its top face: cut from the other end")
    inst2, mans2 = list(inst), list(mans)
    inst2[k] = dataclasses.replace(inst[k], solid=short)
    mans2[k] = _manifold(short)
    bad = unheld_axles(mech, inst2, mans2)
    assert [u["axle"] for u in bad] == [ax.id] and "does not reach through" in bad[0]["why"]


def test_collars_where_they_have_room_push_on_retainers_where_not(built):
    """Every crank bar's axle end carries a push-on retaining washer, not a collar: the coupler sweeps over that
    end a layer above (at the four-bar's folded toggle), and a collar would reach into its layer."""
    mech, _, _ = built
    kinds = {c.id: getattr(CAT.get(c.catalog_id), "kind", "collar") for c in mech.parts_of(Collar)}
    for bar in mech.parts_of(CrankBar):
        top = [c for c in mech.parts_of(Collar) if c.axle == bar.axle and c.z_mm[0] >= bar.z_mm[1] - 1e-6]
        assert len(top) == 1 and kinds[top[0].id] == "push_on_retainer", bar.id
        assert top[0].z_mm[1] - top[0].z_mm[0] < 1.0  # inside the layer gap under the coupler
    assert sum(k == "collar" for k in kinds.values()) > len(list(mech.parts_of(CrankBar)))


def test_a_rod_end_bearing_on_its_rocker_is_held_and_the_rocker_covers_it():
    """The runner's left arm: no stop has room under the forearm's plate at axle m2/axle_A (its elbow rocker's
    pin is beside it), so the rod's end bears on that rocker, grown to cover it; the check reads that off the
    solids, and fails when the mechanism does not say so or the rocker is not there."""
    import math

    from conftest import ROOT

    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.mechfile import load_mechanism
    from solver.kinematics import simulate

    mech = load_mechanism(ROOT / "tests" / "data" / "mechanisms" / "runner.json")
    ax = mech.part("left_arm/m2/axle_A")
    assert ax.ends_on == ("left_arm/m1/C",)
    poses = simulate(mech, 2 * math.pi * np.arange(FRAMED_SAMPLES) / FRAMED_SAMPLES)
    inst = part_instances(mech, Fabrication(), poses)
    mans = part_manifolds(inst)
    assert unheld_axles(mech, inst, mans) == []
    bare = mech.replace_part(dataclasses.replace(ax, ends_on=None))
    bad = unheld_axles(bare, inst, mans)
    assert [u["axle"] for u in bad] == [ax.id] and "lower end" in bad[0]["why"]
    # The rocker turned on its pivot, away from the rod's end, does not hold it either.
    c, sn = math.cos(2.0), math.sin(2.0)
    turn = np.array([[c, -sn, 0, 0], [sn, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    inst2 = [dataclasses.replace(i, matrices=i.matrices @ turn) if i.id == "left_arm/m1/C" else i for i in inst]
    assert [u["axle"] for u in unheld_axles(mech, inst2, mans)] == [ax.id]


def test_the_bar_outline_distance_is_the_hull_of_its_bosses():
    """The outline distance the stops are placed by: a hull of two circles, against a dense polygon of it."""
    from scipy.spatial import ConvexHull

    from cadgen.profiles import point_in_polygon
    from solver.mechanism.build import _capsule_distance

    rng = np.random.default_rng(7)
    a, b, r1, r2 = np.array([3.0, 1.0]), np.array([30.0, 12.0]), 11.0, 4.0
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    ring = np.concatenate([a + r1 * np.c_[np.cos(t), np.sin(t)], b + r2 * np.c_[np.cos(t), np.sin(t)]])
    hull = ring[ConvexHull(ring).vertices]
    pts = rng.uniform(-20, 50, (400, 2))
    got = _capsule_distance(pts, np.broadcast_to(a, pts.shape), np.broadcast_to(b, pts.shape), r1, r2)
    e = np.roll(hull, -1, axis=0) - hull
    for p, d in zip(pts, got):
        s = np.clip(((p - hull) * e).sum(axis=1) / (e * e).sum(axis=1), 0, 1)
        edge = float(np.min(np.linalg.norm(hull + s[:, None] * e - p, axis=1)))
        want = -edge if point_in_polygon(hull, *p) else edge
        assert d == pytest.approx(want, abs=1e-3)


def test_the_crank_shaft_is_held_by_a_collar_on_each_face_of_a_plate(built):
    mech, inst, mans = built
    T = mech.sheet.thickness_mm
    collars = [p for p in mech.parts_of(Collar) if p.axle == "crank/shaft"]
    assert len(collars) == 2 and len({p.limb for p in collars}) == 1
    assert sorted(p.z_mm[0] for p in collars)[1] == pytest.approx(T) and min(p.z_mm[1] for p in collars) == 0.0
    for c in collars:
        bad = unheld_axles(*_without(built, c.id))
        assert [b["axle"] for b in bad] == ["crank/shaft"] and "along its axis" in bad[0]["why"]


def test_every_coupler_is_kept_on_its_pins_by_a_retaining_washer(built):
    """Each coupler has a push-on retaining washer on its crank pin's end, against its face away from the crank;
    without it the check reports the coupler loose."""
    from solver.mechanism import CouplerBar, FourBar, Pin

    mech, inst, mans = built
    couplers = list(mech.parts_of(CouplerBar))
    rings = [p for p in mech.parts_of(Collar) if isinstance(mech.get_part(p.axle), Pin)]
    assert len(rings) == len(couplers) == sum(1 for _ in mech.joints_of(FourBar)) >= 6  # the knees have cams
    ids = {i.id for i in inst}
    for r in rings:
        pin = mech.part(r.axle)
        cup = mech.part(pin.joins[1])
        assert r.id in ids and isinstance(cup, CouplerBar) and r.z_mm[0] == pytest.approx(cup.z_mm[1])
        assert pin.z_mm[1] >= r.z_mm[1] - 1e-9  # the pin reaches through it
        assert CAT.get(r.catalog_id).kind == "push_on_retainer"
    bad = unheld_axles(*_without(built, rings[0].id))
    cup = mech.part(mech.part(rings[0].axle).joins[1])
    assert [b["axle"] for b in bad] == [cup.id] and "pins" in bad[0]["why"]


def test_a_rockers_boss_for_a_sleeve_beside_it_keeps_off_the_next_pivots_retainer(monkeypatch):
    """002_01 with the left upper arm's swing plane turned 40 deg (a generalisation variant): the shoulder's
    rocker carries a boss round the elbow module's bushing beside it. One hull round the hub, the pin's end
    and that boss swept over the elbow's retainer (0.4 mm deep); each boss a lobe from the hub keeps the
    clearance. The planted defect (the one hull back) is seen on the solids."""
    import math

    from conftest import ROOT

    from cadgen import cad
    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.mechfile import load_mechanism
    from cadgen.profiles import hull_of_circles
    from solver.kinematics import simulate

    mech = load_mechanism(ROOT / "tests" / "data" / "mechanisms" / "tilted_arm.json")
    pair = {"left_arm/m1/C", "left_arm/m2/pivot_J/collar_bottom"}
    assert any(pid_ == "left_arm/m1/C" for q in mech.parts_of(Spacer) for pid_ in (q.through or ()))
    poses = simulate(mech, 2 * math.pi * np.arange(4) / 4)

    def gap_and_overlap():
        inst = sorted((i for i in part_instances(mech, Fabrication(), poses, only=pair) if i.id in pair),
                      key=lambda i: i.id)
        assert [i.id for i in inst] == sorted(pair)
        out = []
        for k in range(4):
            a, b = (m.transform(i.matrices[k][:3, :]) for m, i in zip(part_manifolds(inst), inst))
            out.append(((a ^ b).volume(), a.min_gap(b, 5.0)))
        return out

    for vol, gap in gap_and_overlap():
        assert vol == 0.0 and gap >= 1.0 - 0.05
    # Planted: the one hull round every boss.
    monkeypatch.setattr(cad, "union_of_hulls", lambda name, groups, holes, kind="plate", label="": hull_of_circles(
        name, [c for g in groups for c in g], holes, kind, label))
    assert all(vol > 0.01 for vol, _ in gap_and_overlap())
