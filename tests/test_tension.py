"""Belt tension: an idler in each belt's loop on a stud in a slot, the belt's path its length, and a check that
fails when a belt does not fit."""

from __future__ import annotations

import dataclasses
import itertools
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from cadgen.collide import CollisionReport
from cadgen.mechfile import load_mechanism
from parts_catalog import DEFAULT_DIR, load_catalog
from solver.layout import belt_length
from solver.mechanism import Belt, Idler, Nut, Spacer, Stud, Washer
from solver.mechanism.tension import (
    LOOSE_MM,
    MIN_LOOSE_MM,
    MIN_TEETH_IN_MESH,
    TAKE_UP_MM,
    belt_fits,
    belt_path,
    loop_path,
    tension_belts,
)

DATA = Path(__file__).resolve().parent / "data" / "mechanisms"


def test_the_loop_path_is_the_hull_of_the_pitch_circles():
    rng = np.random.default_rng(7)
    for _ in range(20):
        a, b = np.zeros(2), np.array([rng.uniform(40, 160), rng.uniform(-30, 30)])
        ra, rb = rng.uniform(5, 20, 2)
        assert loop_path([(a, ra), (b, rb)])[0] == pytest.approx(belt_length(float(np.linalg.norm(b)), ra, rb),
                                                                 abs=1e-9)
        # An idler pushed out of the span on the right of a -> b (counter-clockwise: a, idler, b).
        u = b / np.linalg.norm(b)
        c = a + rng.uniform(0.2, 0.8) * b + rng.uniform(15, 40) * np.array([u[1], -u[0]])
        length, wraps = loop_path([(a, ra), (c, 6.366), (b, rb)])
        hull, hull_wraps = belt_path([(a, ra), (c, 6.366), (b, rb)], samples=2880)
        assert length == pytest.approx(hull, abs=1e-3)
        assert wraps == pytest.approx(hull_wraps[[0, 1, 2]], abs=0.01) and wraps.sum() == pytest.approx(2 * np.pi)
        with pytest.raises(ValueError):
            loop_path([(a, ra), (b, rb), (c, 6.366)])  # the other way round is not a convex loop


@pytest.mark.parametrize("name", ["walker", "jumping_jacks"])
def test_every_body_belt_has_an_idler_that_takes_it_up(name):
    mech = load_mechanism(DATA / f"{name}.json")
    cat = load_catalog()
    from solver.kinematics import simulate
    from solver.mechanism.tension import _centre

    poses = simulate(mech, np.zeros(1))
    belts = list(mech.parts_of(Belt))
    assert belts and all(b.carrier == "body" for b in belts)
    for belt in belts:
        (idler,) = [q for q in mech.parts_of(Idler) if q.belt == belt.id]
        stud = mech.part(idler.axle)
        assert isinstance(stud, Stud) and stud.position_mm == idler.position_mm and stud.slot_mm == idler.slot_mm
        pulleys = [mech.part(q) for q in belt.pulleys]
        wheels = [(_centre(mech, poses, q), cat.get(q.catalog_id).pitch_radius_mm) for q in pulleys]
        ri = cat.get(idler.catalog_id).pitch_radius_mm
        pitch = cat.get(belt.catalog_id).pitch_length_mm

        def path(at, wheels=wheels, ri=ri):
            return belt_path(wheels + [(np.asarray(at, dtype=float), ri)])

        length, wraps = path(idler.position_mm)
        assert length == pytest.approx(pitch, abs=1e-3)  # as designed, the belt is its path
        # Without the idler the belt would hang slack: it is longer than the two-pulley path.
        assert belt_path(wheels)[0] < pitch - 1.0
        loose, tight = (path(end)[0] - pitch for end in idler.slot_mm)
        assert (loose, tight) == pytest.approx(idler.travel_mm, abs=1e-3)
        assert -LOOSE_MM - 1e-3 <= loose <= -MIN_LOOSE_MM and tight == pytest.approx(TAKE_UP_MM, abs=1e-3)
        for (_, r), w, q in zip(wheels, wraps, pulleys):
            assert w * cat.get(q.catalog_id).teeth / (2 * math.pi) >= MIN_TEETH_IN_MESH - 0.05
        assert min(wraps[:2]) == pytest.approx(math.radians(idler.wrap_deg), abs=0.01)


def test_a_stud_carries_its_stack_in_order_and_clamps_the_plate():
    mech = load_mechanism(DATA / "walker.json")
    T = mech.sheet.thickness_mm
    studs = list(mech.parts_of(Stud))
    assert len(studs) == 8
    for stud in studs:
        low, top = stud.z_mm
        pieces = []
        for f in mech.parts:
            if isinstance(f, (Nut, Washer)) and f.rod == stud.id:
                pieces += [(low + a, low + a + f.thickness_mm, f.kind) for a in f.at_mm]
            elif isinstance(f, (Idler, Spacer)) and f.axle == stud.id:
                pieces.append((*f.z_mm, f.kind))
        pieces.append((0.0, T, "plate"))
        pieces.sort()
        kinds = [k for _, _, k in pieces]
        assert kinds == ["hex_nut", "washer", "idler", "washer", "spacer", "washer", "plate", "washer", "hex_nut"]
        for (_, z1, _), (z0, _, _) in itertools.pairwise(pieces):
            assert 0.0 <= z0 - z1 <= 0.051  # face to face, a hair apart: one clamped stack
        assert pieces[0][0] == pytest.approx(low) and pieces[-1][1] == pytest.approx(top)  # flush with both nuts


def _without_tensioner(mech, belt_id):
    idler = next(q for q in mech.parts_of(Idler) if q.belt == belt_id)
    gone = {idler.id, idler.axle} | {p.id for p in mech.parts if p.axle == idler.axle or
                                     getattr(p, "rod", None) == idler.axle}
    return mech.replace(parts=tuple(p for p in mech.parts if p.id not in gone))


def test_the_check_fails_on_a_belt_without_its_idler_or_with_it_off_its_slot():
    mech = load_mechanism(DATA / "walker.json")
    cat = load_catalog()
    assert belt_fits(mech, cat) == ([], [])
    belt = "left_leg/drive/belt"
    bad, untensioned = belt_fits(_without_tensioner(mech, belt), cat)
    assert untensioned == [belt] and [b["belt"] for b in bad] == [belt] and "hangs slack" in bad[0]["why"]
    # The idler pushed past its slot's tight end: the belt could not go on, and the idler is off its stud.
    idler = next(q for q in mech.parts_of(Idler) if q.belt == belt)
    (x0, y0), (x1, y1) = idler.slot_mm
    past = (x1 + (x1 - x0), y1 + (y1 - y0))
    bad, _ = belt_fits(mech.replace_part(dataclasses.replace(idler, position_mm=past)), cat)
    whys = " ".join(b["why"] for b in bad)
    assert "is too short to fit" in whys and "not on its stud's slot" in whys
    report = CollisionReport(1, 0, 0, 0, (), (), 1.0, (1.0,), belts=tuple(bad))
    assert not report.ok and "belts that do not fit" in report.state


def test_a_catalogue_without_idlers_leaves_the_belts_exact(tmp_path):
    folder = tmp_path / "catalog"
    shutil.copytree(DEFAULT_DIR, folder, ignore=shutil.ignore_patterns("*.py", "__pycache__", "idlers_gt2.csv"))
    cat = load_catalog(folder)
    assert cat.idlers == ()
    mech = _without_tensioner(load_mechanism(DATA / "walker.json"), "left_arm/m1/Q")
    assert tension_belts(mech, cat) == mech


def _plate_outside(mech, cat, poses) -> dict[str, float]:
    """How far the link plates as cut stand outside the model the tensioners keep their studs clear of (mm,
    the worst outline point of each plate over the sampled angles; negative: inside)."""
    from cadgen.cad import laser_profiles
    from cadgen.fabrication import Fabrication
    from solver.mechanism import LinkPlate
    from solver.mechanism.build import _distance

    out = {}
    profiles = laser_profiles(mech, Fabrication(), only={p.id for p in mech.parts_of(LinkPlate)})
    for p in mech.parts_of(LinkPlate):
        o, a = poses.link_origin[p.link], poses.link_angle[p.link]
        ca, sa = np.cos(a), np.sin(a)
        out[p.id] = max(float(_distance(mech, cat, poses, p, o + np.stack([ca * x - sa * y, sa * x + ca * y], 1)).max())
                        for x, y, _ in profiles[p.id].outer)
    return out


@pytest.mark.parametrize("name", ["walker", "runner"])
def test_the_tensioners_model_of_a_link_plate_holds_the_plate_as_cut(name, monkeypatch):
    """An idler's stud is kept clear of a link plate by a model of it: that model must hold the plate as cadgen
    cuts it, its width and every boss (an axle it carries, a pin through it or reaching into it). It was a 14 mm
    bar from hub to end: a longer thigh's cam follower axle (off the plate's axis) stood 18-26 mm out of it, and
    a co-designed 23_15 put a drive belt's idler stud 3 mm into a plate. Planted: the carried axles and pins
    left out of the model."""
    from solver.kinematics import simulate
    from solver.mechanism import build

    mech = load_mechanism(DATA / f"{name}.json")
    cat = load_catalog()
    poses = simulate(mech, np.linspace(0, 2 * np.pi, 6, endpoint=False))
    outside = _plate_outside(mech, cat, poses)
    assert max(outside.values()) < 0.0, outside

    real = build.circles_hull
    monkeypatch.setattr(build, "circles_hull", lambda circles: real(circles[:2]))  # hub and far end only
    planted = _plate_outside(mech, cat, poses)
    assert max(planted.values()) > 5.0, planted
