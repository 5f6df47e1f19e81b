"""Collision check: a forced collision is caught with the right pair, intended contacts are not reported."""

from __future__ import annotations

import dataclasses
import json

import build123d as bd
import pytest
from conftest import CHECK_SAMPLES, ROOT

from cadgen.cad import Fabrication
from cadgen.cli import main
from cadgen.collide import _manifold, check_collisions, write_report
from cadgen.design import load_design

SAMPLES = CHECK_SAMPLES


@pytest.fixture(scope="module")
def mech(framed_walker_24):
    return framed_walker_24[0]


@pytest.fixture(scope="module")
def solids(framed_walker_24):
    """The walker as built (frame included) at SAMPLES crank angles: instances and meshes."""
    return {"instances": framed_walker_24[1], "manifolds": framed_walker_24[2]}


@pytest.fixture(scope="module")
def report(mech, solids):
    return check_collisions(mech, Fabrication(), SAMPLES, **solids)


def test_a_known_clearance_is_measured():
    a = _manifold(bd.Box(10, 10, 3))
    b = _manifold(bd.Box(10, 10, 3).moved(bd.Location((12.0, 0, 0))))
    assert a.min_gap(b, 5.0) == pytest.approx(2.0, abs=1e-4)
    assert (a ^ b).volume() == pytest.approx(0.0, abs=1e-9)


def test_no_part_collides_with_another_of_its_own_limb(report):
    assert report.pairs_checked > 1000 and report.pairs_after_broad_phase < report.pairs_checked
    same = [(c.a, c.b) for c in report.collisions if c.a.split("/")[0] == c.b.split("/")[0]]
    assert same == []


def test_intended_contacts_are_verified_fits_and_clear(report):
    pairs = {frozenset((c.a, c.b)) for c in report.collisions}
    fits = {frozenset((f["a"], f["b"])): f["kind"] for f in report.fits}
    for limb in ("left_leg", "right_arm"):
        for a, b, kind in (("m1/D", "m1/A", "mesh"), ("m1/pin_B", "m1/H", "pivot"), ("m1/pin_C", "m1/H", "pivot"),
                           ("m1/P", "m1/Q", "belt"), ("m1/axle_A", "m1/A", "keyed"), ("m1/bond", "l1/plate", "bond"),
                           ("m1/pivot_J", "m2/D", "keyed"), ("m1/pivot_J", "m1/C", "free")):
            pair = frozenset((f"{limb}/{a}", f"{limb}/{b}"))
            assert fits.get(pair) == kind and pair not in pairs


def test_the_smallest_clearance_is_between_parts_in_relative_motion(report, solids):
    """Two parts that keep one shape to each other (on one link, or a washer turning about its own axis beside
    a crank pin on that axle: the walker's 1.02 mm once) have no clearance to keep. The reported pair moves."""
    import numpy as np

    import cadgen.collide as collide

    c = report.closest
    inst = {i.id: (k, i) for k, i in enumerate(solids["instances"])}
    (ka, a), (kb, b) = inst[c["a"]], inst[c["b"]]
    every = np.arange(SAMPLES)
    assert not c["fixed_relative"] and not collide._rigid(a, b, every)
    for (k, i), other in (((ka, a), b), ((kb, b), a)):
        m = solids["manifolds"][k]
        for axis in collide._own_axes(i, m):
            assert not (collide._spins(i, other, axis) and collide._round_about(m, axis)), (c, i.id, axis)
    gap = solids["manifolds"][ka].transform(a.matrices[0][:3, :]).min_gap(
        solids["manifolds"][kb].transform(b.matrices[0][:3, :]), 20.0)
    assert gap >= report.min_clearance_mm - 0.02


def test_a_forced_collision_is_caught(mech):
    # Put every module's rocker C into its crank B's layer: where the two sweep across each other
    # the check must name exactly that pair, at some angles only.
    bad = mech
    for rocker in [p for p in mech.parts if p.id.endswith("/C")]:
        bad = bad.replace_part(dataclasses.replace(rocker, z_mm=mech.part(rocker.id[:-1] + "B").z_mm))
    rep = check_collisions(bad, Fabrication(), SAMPLES)
    hit = [c for c in rep.collisions if c.a.split("/")[:2] == c.b.split("/")[:2]
           and {c.a.rsplit("/", 1)[1], c.b.rsplit("/", 1)[1]} == {"B", "C"}]
    assert hit, "no crank/rocker pair was caught"
    assert any(0 < len(c.angles_deg) < SAMPLES for c in hit)
    assert all(c.max_depth_mm > 0 for c in hit)
    # Every new collision within a limb involves a rocker that was moved.
    same = [c for c in rep.collisions if c.a.split("/")[0] == c.b.split("/")[0]]
    assert all(c.a.endswith("/C") or c.b.endswith("/C") for c in same)


def test_report_files_and_cli(report, mech, tmp_path, capsys):
    files = write_report(report, tmp_path)
    doc = json.loads(files[0].read_text())
    assert set(doc) >= {"samples", "pairs_checked", "collisions", "too_close", "clearance_mm", "min_clearance_mm", "time_s"}
    assert doc["samples"] == SAMPLES and files[2].read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "mechanism.json").write_text(mech.dumps())
    code = main(["check", str(tmp_path), "--samples", "6", "--quiet"])
    assert code == (0 if report.ok else 1)
    assert main(["check", str(tmp_path / "nope.json"), "--quiet"]) == 2
    assert main(["check", str(tmp_path), "--samples", "0", "--quiet"]) == 2


def test_fixed_pairs_measured_once_give_the_same_report(mech, solids, report, monkeypatch):
    import cadgen.collide as collide

    # The walker has pairs fixed to each other among the candidates (else this test would prove nothing).
    found = []
    real = collide._rigid
    monkeypatch.setattr(collide, "_rigid", lambda a, b, idx: found.append(real(a, b, idx)) or found[-1])
    check_collisions(mech, Fabrication(), SAMPLES, **solids)
    assert any(found) and not all(found)
    # Measuring every pair at every angle (no shortcut for pairs fixed to each other) changes nothing.
    monkeypatch.setattr(collide, "_rigid", lambda a, b, idx: False)
    slow = check_collisions(mech, Fabrication(), SAMPLES, **solids)
    assert slow.clearance_by_angle == pytest.approx(report.clearance_by_angle, abs=1e-9)
    assert [(c.a, c.b, c.angles_deg) for c in slow.collisions] == [(c.a, c.b, c.angles_deg) for c in report.collisions]
    assert slow.min_clearance_mm == pytest.approx(report.min_clearance_mm, abs=1e-9)


def test_rigid_pairs_are_told_apart_from_moving_ones():
    import numpy as np

    from cadgen.cad import Instance
    from cadgen.collide import _rigid

    n = 12
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    moving = np.tile(np.eye(4), (n, 1, 1))
    moving[:, 0, 0], moving[:, 0, 1], moving[:, 1, 0], moving[:, 1, 1] = np.cos(t), -np.sin(t), np.sin(t), np.cos(t)
    riding = moving.copy()
    riding[:, :3, 3] = np.einsum("nij,j->ni", moving[:, :3, :3], [10.0, 0, 0])  # 10 mm along the turning part
    still = np.tile(np.eye(4), (n, 1, 1))
    mk = lambda m: Instance("x", None, "g", "axle", None, m, None, None)  # noqa: E731
    idx = np.arange(n)
    assert _rigid(mk(moving), mk(riding), idx)
    assert not _rigid(mk(moving), mk(still), idx)
    assert _rigid(mk(still), mk(still), idx)


def test_turning_shafts_measured_at_a_few_angles_give_the_same_report(mech, solids, monkeypatch):
    import cadgen.collide as collide

    # The shortcut is taken (shafts turning in their holes), else this would prove nothing. SAMPLES angles:
    # more than the shortcut's 8, so some are skipped.
    seen = []
    real = collide._spins
    monkeypatch.setattr(collide, "_spins", lambda *a: seen.append(real(*a)) or seen[-1])
    fast = check_collisions(mech, Fabrication(), SAMPLES, **solids)
    assert sum(seen) > 20
    # Measuring those pairs (and the pairs that keep one shape to each other) at every angle finds the same
    # overlaps (none) and the same fits, and the same
    # clearances to within the meshes' chordal error: a round part past another is measured once when it
    # turns, and its facets then face the other part one way only (a collar's facet against a passing pin
    # at one angle, its vertex at another).
    slow = check_collisions(mech, Fabrication(), SAMPLES, every_angle=True, **solids)
    assert [(c.a, c.b, c.angles_deg) for c in slow.collisions] == [(c.a, c.b, c.angles_deg) for c in fast.collisions]
    assert slow.fits == fast.fits
    assert slow.min_clearance_mm == pytest.approx(fast.min_clearance_mm, abs=collide.MESH_LINEAR_MM)


def test_sections_and_meshes_give_the_same_report(mech, solids, report):
    # Two prisms with parallel axes are measured by their sections (2-D); by their meshes (3-D) every pair
    # gives the same overlaps, fits, ring shares and clearances, to the meshes' facets.
    import numpy as np

    slow = check_collisions(mech, Fabrication(), SAMPLES, use_sections=False, **solids)
    assert [(c.a, c.b, c.angles_deg) for c in slow.collisions] == [(c.a, c.b, c.angles_deg) for c in report.collisions]
    assert [(f["a"], f["b"], f["kind"]) for f in slow.fits] == [(f["a"], f["b"], f["kind"]) for f in report.fits]
    fast_support = {(f["a"], f["b"]): f.get("support") for f in report.fits}
    for f in slow.fits:
        if "support" in f:
            assert fast_support[(f["a"], f["b"])] == pytest.approx(f["support"], abs=0.01), f
    assert slow.unsupported == report.unsupported
    a, b = np.array(slow.clearance_by_angle), np.array(report.clearance_by_angle)
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    assert a[np.isfinite(a)] == pytest.approx(b[np.isfinite(b)], abs=0.01)
    assert slow.min_clearance_mm == pytest.approx(report.min_clearance_mm, abs=0.01)


def test_the_bounding_box_gap_is_never_more_than_the_parts_gap():
    """The check passes over a pair where its boxes, each in its own frame, lie farther apart than the search:
    sound only if the boxes' gap is a lower bound of the parts' gap at every pose (random boxes, turned and
    moved at random, seeded), and tight for two boxes side by side."""
    import manifold3d
    import numpy as np
    from scipy.spatial.transform import Rotation

    from cadgen.collide import _box_gaps

    rng = np.random.default_rng(7)
    n = 200
    size_a, size_b = rng.uniform(1, 30, (n, 3)), rng.uniform(1, 30, (n, 3))
    ma, mb = np.tile(np.eye(4), (n, 1, 1)), np.tile(np.eye(4), (n, 1, 1))
    ma[:, :3, :3], mb[:, :3, :3] = Rotation.random(n, rng).as_matrix(), Rotation.random(n, rng).as_matrix()
    ma[:, :3, 3], mb[:, :3, 3] = rng.uniform(-30, 30, (n, 3)), rng.uniform(-30, 30, (n, 3))
    bound = np.array([_box_gaps(np.array([[0, 0, 0], sa]), np.array([[0, 0, 0], sb]), ma[k:k + 1], mb[k:k + 1])[0]
                      for k, (sa, sb) in enumerate(zip(size_a, size_b))])
    exact = np.array([manifold3d.Manifold.cube(tuple(sa)).transform(ma[k, :3, :]).min_gap(
        manifold3d.Manifold.cube(tuple(sb)).transform(mb[k, :3, :]), 200.0)
        for k, (sa, sb) in enumerate(zip(size_a, size_b))])
    assert np.all(bound <= exact + 1e-9)
    assert (exact > 0).sum() > n / 4 and (bound > 0).sum() > n / 8  # apart often, and often seen to be
    side = np.tile(np.eye(4), (1, 1, 1))
    side[0, :3, 3] = (13.0, 0.0, 0.0)
    box = np.array([[0, 0, 0], [10, 10, 3.0]])
    assert _box_gaps(box, box, np.eye(4)[None], side)[0] == pytest.approx(3.0)


def test_prisms_and_round_parts_are_read_off_the_meshes():
    from cadgen.collide import _prism, _round_about

    plate = _manifold(bd.Box(30, 10, 3) - bd.Cylinder(2, 3))
    assert _prism(plate, 2.0) is not None
    # A flange, a counterbore, a chamfer: no prism.
    flanged = _manifold(bd.Cylinder(5, 6) + bd.Cylinder(8, 1).moved(bd.Location((0, 0, 2.5))))
    bored = _manifold(bd.Box(20, 20, 3) - bd.Cylinder(4, 1).moved(bd.Location((0, 0, 1))))
    chamfered = _manifold(bd.chamfer(bd.Box(20, 20, 3).edges().group_by(bd.Axis.Z)[-1], 0.5))
    assert _prism(flanged, 2.0) is None and _prism(bored, 2.0) is None and _prism(chamfered, 2.0) is None
    rod = _manifold(bd.Cylinder(2.5, 40))
    d_rod = _manifold(bd.Cylinder(2.5, 40) - bd.Box(5, 5, 40).moved(bd.Location((0, 4.5, 0))))
    hexagon = _manifold(bd.extrude(bd.RegularPolygon(4, 6), 3))
    for m, round_ in ((rod, True), (d_rod, False), (hexagon, False), (plate, False)):
        assert _round_about(m, (0.0, 0.0)) is round_
        assert _round_about(m, (0.0, 0.0), _prism(m, 2.0)) is round_
    assert not _round_about(rod, (1.0, 0.0))  # round, but not about that axis


def test_a_prism_pair_overlap_is_its_sections_times_its_depth():
    import numpy as np

    from cadgen.collide import _prism, _prism_pair

    a = _prism(_manifold(bd.Box(10, 10, 3)), 2.0)
    b = _prism(_manifold(bd.Box(10, 10, 3)), 2.0)
    shift = np.eye(4)
    shift[:3, 3] = (6.0, 0.0, 1.0)  # 4 mm x 10 mm of section, 2 mm deep
    v, depth, gap = _prism_pair(a, b, shift, False, 2.0)
    assert v == pytest.approx(80.0, rel=1e-6) and depth == pytest.approx(2.0) and gap == -np.inf
    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # turned over about x: still parallel axes
    flip[:3, 3] = (0.0, 0.0, 4.0)
    assert _prism_pair(a, b, flip, True, 2.0) == (0.0, 0.0, np.inf)  # 1 mm apart along z: no overlap
    far = np.eye(4)
    far[:3, 3] = (13.0, 0.0, 0.0)
    assert _prism_pair(a, b, far, False, 2.0) == (0.0, 0.0, 2.0)  # 3 mm apart: past the search
    # Nearer than the search: the exact gap, as the meshes give it: beside (1 mm), across the layers' gap
    # over an overlap of the sections (1 mm), and both (0.5 mm along z, 1 mm aside, turned 30 deg).
    box = _manifold(bd.Box(10, 10, 3))
    turn = np.array([[np.cos(0.5236), -np.sin(0.5236), 0.0], [np.sin(0.5236), np.cos(0.5236), 0.0], [0, 0, 1]])
    for rot, move, want in ((np.eye(3), (11.0, 0.0, 0.0), 1.0), (np.eye(3), (5.0, 2.0, 4.0), 1.0),
                            (turn, (11.0 + 5 * (np.cos(0.5236) + np.sin(0.5236)) - 5, 0.0, 3.5), None)):
        near = np.eye(4)
        near[:3, :3], near[:3, 3] = rot, move
        v, depth, gap = _prism_pair(a, b, near, False, 2.0)
        meshes = box.min_gap(box.transform(near[:3, :]), 2.0)
        assert v == 0.0 and depth == 0.0 and gap == pytest.approx(meshes, abs=1e-6)
        if want is not None:
            assert gap == pytest.approx(want, abs=1e-6)
    assert 0.5 < gap < 2.0
    tilted = np.eye(4)
    tilted[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    assert _prism_pair(a, b, tilted, False, 2.0) is None  # axes not parallel: the meshes


def test_prisms_are_meshed_from_their_outline_and_the_rest_by_occ():
    import tempfile

    import cadgen.collide as collide

    def meshed(solid):  # OCC's mesher, as for any solid that is no prism
        with tempfile.TemporaryDirectory() as d, pytest.MonkeyPatch.context() as mp:
            mp.setattr(collide, "_extruded", lambda s: None)
            return _manifold(solid, d)

    spline = bd.Spline((0, 0), (8, 3), (15, -2), (22, 0))
    outline = bd.make_face(bd.Wire([spline, bd.Line((22, 0), (22, 9)), bd.Line((22, 9), (0, 9)),
                                    bd.Line((0, 9), (0, 0))]))
    prisms = {
        "plate with holes": bd.Box(30, 10, 3) - bd.Cylinder(2, 3) - bd.Cylinder(1, 3).moved(bd.Location((8, 0, 0))),
        "spline edge": bd.extrude(outline, 3),
        "D-shaft": bd.Cylinder(2.5, 40) - bd.Box(5, 5, 40).moved(bd.Location((0, 4.5, 0))),
        "tube": bd.Cylinder(3, 8) - bd.Cylinder(2.5, 8),
    }
    for name, solid in prisms.items():
        fast = collide._extruded(solid)
        assert fast is not None, name
        # Both meshes lie within the chordal sag of the walls: apart by at most twice that over the walls.
        walls = sum(f.area for f in solid.faces() if abs(f.normal_at().Z) < 0.5)
        band = 2 * collide.MESH_LINEAR_MM * walls
        assert fast.volume() == pytest.approx(solid.volume, abs=band / 2), name
        slow = meshed(solid)
        assert (fast - slow).volume() + (slow - fast).volume() < band, name
    # An outline that lost a ring (a hole 2 mm across) is not the cap's: the solid is meshed by OCC.
    real = collide._cap_outline
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(collide, "_cap_outline", lambda face: [r for r in real(face) if len(r) < 20 or
                                                          max(abs(x - 8) for x, _ in r) > 1.5])
        assert collide._extruded(prisms["plate with holes"]) is None
        assert collide._extruded(prisms["spline edge"]) is not None
    others = {
        "flange": bd.Cylinder(5, 6) + bd.Cylinder(8, 1).moved(bd.Location((0, 0, 2.5))),
        "counterbore": bd.Box(20, 20, 3) - bd.Cylinder(4, 1).moved(bd.Location((0, 0, 1))),
        "chamfer": bd.chamfer(bd.Box(20, 20, 3).edges().group_by(bd.Axis.Z)[-1], 0.5),
        "cross hole": bd.Cylinder(5, 10) - bd.Cylinder(1, 12).rotate(bd.Axis.X, 90),
        "tilted": bd.Box(10, 10, 3).rotate(bd.Axis.X, 30),
        "sphere": bd.Sphere(4),
    }
    for name, solid in others.items():
        assert collide._extruded(solid) is None, name
        assert _manifold(solid).volume() == pytest.approx(solid.volume, rel=0.01), name


def test_parts_in_relative_motion_closer_than_the_clearance_fail(mech, report):
    """The check asks the mechanism's clearance (1 mm by default) of every pair in relative motion, and
    AXIAL_CLEARANCE_MM of what stands proud in a layer gap: each four-bar module's pin B pushed 0.3 mm further
    out (0.2 mm under the rocker C sweeping over it) is too close, not overlapping, and fails the check; asking
    3 mm of the walker as built fails it too."""
    from cadgen.collide import AXIAL_CLEARANCE_MM

    assert report.ok and report.clearance_mm == mech.layout.clearance_mm == 1.0 and not report.too_close
    assert report.closest_axial["clearance_mm"] >= AXIAL_CLEARANCE_MM - 0.02
    bad = mech
    for pin in [p for p in mech.parts if p.id.endswith("/pin_B")]:
        rocker = mech.part(pin.id.replace("pin_B", "C"))
        lo, hi = pin.z_mm
        assert rocker.z_mm[0] - hi == pytest.approx(0.5)
        bad = bad.replace_part(dataclasses.replace(pin, z_mm=(lo + 0.3, hi + 0.3)))
    rep = check_collisions(bad, Fabrication(), SAMPLES)
    close = [t for t in rep.too_close if {t["a"].rsplit("/", 1)[1], t["b"].rsplit("/", 1)[1]} == {"C", "pin_B"}]
    # (the knees have cams: of the four-bars' rockers, some never pass over their pin B at these 24 angles)
    assert len(close) >= 1 and all(t["min_gap_mm"] == pytest.approx(0.2, abs=0.02) for t in close)
    assert not rep.ok and "closer than 1 mm" in rep.state and not rep.collisions
    strict = check_collisions(mech, Fabrication(), 4, min_clearance_mm=3.0)  # (any 4 angles have such pairs)
    assert not strict.ok and strict.too_close and all(t["min_gap_mm"] < 3.0 - 0.02 for t in strict.too_close)
