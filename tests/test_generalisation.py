"""New motions made from the shipped clips build a collision-free mechanism, or are refused in one line.

A small sample runs here; ``benchmarks/bench_generalisation.py`` runs the whole set and prints a table.
"""

from __future__ import annotations

import pytest
from conftest import clip_path
from variants import frozen, idle_start, speed, write_variant

from cadgen.design import load_design

CASES = [
    ("07_01", frozen("LeftArm")),  # a fixed root bone: its link used to sit inside the body plate (2 collisions)
    ("09_01", idle_start(1.0)),  # a still second first: the "cycle" used to be that second (no motion)
    ("002_01", speed(1.5)),
    # A coronal arm with its root bone frozen: its plate finds no foot, and its mitre bracket was left out
    # with it (the output axle then loose) until the bracket was planned on its own.
    ("23_15", frozen("LeftArm")),
]


@pytest.mark.parametrize("name,variant", CASES, ids=[f"{n}-{v.name}" for n, v in CASES])
def test_variant_solves_and_turns_without_a_collision(tmp_path, name, variant):
    from cadgen.api import check, solve

    design = load_design(write_variant(clip_path(name), variant, tmp_path))
    sol = solve(design)
    assert sol.ok and sol.mechanism is not None
    # The machine as built: framed (frame, stand, brackets) and turned.
    rep = check(sol, samples=24, out=tmp_path / "check").report
    assert rep.ok, ([(c.a, c.b) for c in rep.collisions], rep.unheld, rep.unsupported, rep.unrealised)
    assert rep.min_clearance_mm >= 0.5
    worst = max(v for bones in sol.final.values() for v in bones.values())
    assert worst < 20.0, sol.final


def test_the_new_variants_change_what_they_say():
    """The skeleton, frame-rate and tilt variants edit the clip as named (read back from their BVH text)."""
    import tempfile
    from pathlib import Path

    import numpy as np
    from scipy.spatial.transform import Rotation
    from variants import bvh_text, resampled, scaled, tilted

    from solver.bvh import read_bvh

    src = clip_path("07_01")
    clip = read_bvh(src)

    def back(v):
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "v.bvh"
            p.write_text(bvh_text(src, v))
            return read_bvh(p)

    big = back(scaled(2.0))
    assert all(np.allclose(np.asarray(a.offset) * 2, b.offset, atol=1e-5) for a, b in zip(clip.joints, big.joints))
    half = back(resampled(60.0))
    assert half.frame_time == pytest.approx(1 / 60, rel=1e-5)
    assert (half.n_frames - 1) * half.frame_time == pytest.approx((clip.n_frames - 2) * clip.frame_time, abs=0.02)
    joint = next(j for j in clip.joints if j.name == "LeftUpLeg")
    turned = back(tilted("LeftUpLeg", 20.0))
    rot = [(k, ch[0]) for k, ch in enumerate(joint.channels) if ch.endswith("rotation")]
    cols = [joint.first_channel + k for k, _ in rot]
    seq = "".join(a for _, a in rot)
    a = Rotation.from_euler(seq, clip.motion[:, cols], degrees=True)
    b = Rotation.from_euler(seq, turned.motion[:, cols], degrees=True)
    rel = (b * a.inv()).as_rotvec(degrees=True)  # the same 20 deg turn about y at every frame
    assert np.allclose(rel, [0.0, 20.0, 0.0], atol=1e-3)
    # Both arms raised sideways: 90 deg about the forward axis (z), the right arm the other way.
    from variants import raised

    up = back(raised("LeftArm", "RightArm", 90.0))
    for name, deg in (("LeftArm", 90.0), ("RightArm", -90.0)):
        joint = next(j for j in clip.joints if j.name == name)
        rot = [(k, ch[0]) for k, ch in enumerate(joint.channels) if ch.endswith("rotation")]
        cols = [joint.first_channel + k for k, _ in rot]
        seq = "".join(a for _, a in rot)
        a = Rotation.from_euler(seq, clip.motion[:, cols], degrees=True)
        b = Rotation.from_euler(seq, up.motion[:, cols], degrees=True)
        assert np.allclose((b * a.inv()).as_rotvec(degrees=True), [0.0, 0.0, deg], atol=1e-3)


def test_a_fixed_root_links_axles_pass_through_the_body_plate_under_it(tmp_path):
    """A frozen upper arm's link plate lies on the body plate: every axle in it goes on through the body plate
    (a hole there, a bearing fit), and no stop of it is inside the body plate's layer (a collar below the link
    plate used to sit in the body plate wherever the body plate reached under the axle)."""
    import math

    from cadgen.api import solve
    from cadgen.cad import laser_profiles
    from cadgen.collide import fits
    from cadgen.fabrication import Fabrication
    from solver.mechanism import Axle, Rigid

    sol = solve(load_design(write_variant(clip_path("07_01"), frozen("LeftArm"), tmp_path)))
    mech = sol.mechanism
    T = float(mech.sheet.thickness_mm)
    fixed = {j.child: float(j.offset_rad) for j in mech.joints_of(Rigid) if j.parent == "body"}
    assert fixed, "the frozen root bone's link is not fixed to the body"
    on = [ax for ax in mech.parts_of(Axle) if ax.carrier in fixed]
    assert any(math.hypot(*ax.position_mm) > 1.0 for ax in on), "no axle away from the joint on the fixed link"
    body = {g: laser_profiles(mech, Fabrication()).get(f"{g}/body_plate") for g in {ax.limb for ax in on}}
    kinds = {frozenset((f.a, f.b)): f.kind for f in fits(mech, _instances(mech))}
    for ax in on:
        assert float(ax.z_mm[0]) < 0.0 < T < float(ax.z_mm[1]), (ax.id, ax.z_mm)
        for q in mech.on_axle(ax.id):
            if q.id != ax.id and q.z_mm is not None:
                z0, z1 = (float(v) for v in q.z_mm)
                assert z1 <= 1e-6 or z0 >= T - 1e-6, f"{q.id} at {q.z_mm} is inside the body plate (0 to {T})"
        x, y = ax.position_mm
        t = fixed[ax.carrier]
        bx, by = x * math.cos(t) - y * math.sin(t), x * math.sin(t) + y * math.cos(t)
        prof = body[ax.limb]
        assert any(math.hypot(h.x - bx, h.y - by) < 1e-6 for h in prof.holes), f"no hole for {ax.id}"
        assert kinds.get(frozenset((ax.id, f"{ax.limb}/body_plate"))) == "bearing"


def _instances(mech):
    from cadgen.cad import part_instances
    from cadgen.fabrication import Fabrication
    from solver.kinematics import simulate

    import numpy as np

    return part_instances(mech, Fabrication(), simulate(mech, np.linspace(0, 2 * np.pi, 4, endpoint=False)))


def test_a_fixed_forearm_is_pinned_to_the_upper_arm_and_leaving_the_pins_out_fails(tmp_path):
    """A frozen forearm's plate lies on the upper arm's plate at the elbow, nothing turning there: two bond
    pins through both plates hold it at its angle (a rigid joint with no feature used to pass the check, the
    forearm free to swing on nothing). Planted: without the pins the joint is reported unrealised."""
    from cadgen.api import solve
    from cadgen.collide import unrealised_joints
    from solver.mechanism import Pin, Rigid

    mech = solve(load_design(write_variant(clip_path("07_01"), frozen("LeftForeArm"), tmp_path))).mechanism
    rigid = [j for j in mech.joints_of(Rigid)]
    assert any(j.parent != "body" for j in rigid), rigid
    assert unrealised_joints(mech) == []
    for j in rigid:
        pins = [p for p in mech.parts_of(Pin) if p.fit == "bond" and f"{j.child}/plate" in p.joins]
        assert len(pins) == 1 and pins[0].quantity == 2, (j, pins)
        bad = unrealised_joints(mech.replace(parts=tuple(p for p in mech.parts if p.id != pins[0].id)))
        assert [b["child"] for b in bad] == [j.child], bad


def test_a_still_coronal_arm_is_laid_in_the_sagittal_plane_and_builds_clean(tmp_path):
    """Both joints of a coronal arm frozen: no bone moves, its plane says nothing, and the arm is laid in the
    sagittal plane (a warning says so) as two rigid plates on a body plate the tie rods carry; the machine
    checks clean (a still arm left coronal or transverse found no posts or foot: its plates hung on nothing)."""
    import dataclasses

    from variants import Variant

    from cadgen.api import check, solve
    from solver.analysis import analyze
    from solver.bvh import read_bvh

    upper, fore = frozen("LeftArm"), frozen("LeftForeArm")

    def both(c):
        m, _ = upper.edit(c)
        return fore.edit(dataclasses.replace(c, motion=m))

    design = load_design(write_variant(clip_path("23_15"), Variant("left arm still", both), tmp_path))
    a = analyze(read_bvh(design.bvh))
    arm = next(c for c in a.chains if c.name == "left_arm")
    assert arm.plane == "sagittal" and all(b.fixed for b in arm.bones)
    assert any("left_arm: no bone moves" in w for w in a.warnings), a.warnings
    assert next(c for c in a.chains if c.name == "right_arm").plane == "coronal"
    sol = solve(design)
    rep = check(sol, samples=24, out=tmp_path / "check").report
    assert rep.ok, (rep.state, [(c.a, c.b) for c in rep.collisions], rep.loose, rep.tilting, rep.wobbly)
