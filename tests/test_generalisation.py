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
