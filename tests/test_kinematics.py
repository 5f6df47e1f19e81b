"""The kinematic model: closure of every four-bar, belts, periodicity, agreement with the fit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import clip_path

from solver.analysis import analyze
from solver.bvh import read_bvh
from cadgen_base.errors import CadgenError
from solver.kinematics import simulate
from solver.layout import solve_layout
from solver.mechanism import Belt, BeltDrive, Drive, FourBar, Mechanism, Mesh, build_mechanism
from solver.motion import fit_motion

ANGLES = np.radians(np.arange(360.0))


@pytest.fixture(scope="module", params=["09_01", "23_15"])
def mech(request):
    a = analyze(read_bvh(clip_path(request.param)))
    fit = fit_motion(a)
    mech = build_mechanism(request.param, a, fit, solve_layout(a, fit))
    # What the CAD layer reads back from mechanism.json is the same mechanism.
    assert Mechanism.from_json(mech.to_json()) == mech
    return mech, fit


def test_fourbars_close_at_every_angle(mech):
    m, _ = mech
    poses = simulate(m, ANGLES)
    n = 0
    for j in m.joints_of(FourBar):
        b, c, g, h = j.bars_mm
        ends = poses.coupler_ends[j.coupler]
        # The document stores positions to 1e-9 mm-ish, so 1e-7 relative (nanometres) is the floor.
        np.testing.assert_allclose(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1), h, rtol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(ends[:, 0] - poses.part_center[j.parent], axis=1), b, rtol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(ends[:, 1] - poses.part_center[j.child], axis=1), c, rtol=1e-7)
        ground = np.linalg.norm(poses.part_center[j.child] - poses.part_center[j.parent], axis=1)
        np.testing.assert_allclose(ground, g, rtol=1e-6)
        n += 1
    assert n == 8


def test_belt_pulleys_keep_their_distance(mech):
    m, _ = mech
    poses = simulate(m, ANGLES)
    belts = [p for p in m.parts_of(Belt) if p.id.endswith("/Q")]
    assert belts
    for b in belts:
        p, r = b.pulleys
        dist = np.linalg.norm(poses.part_center[p] - poses.part_center[r], axis=1)
        np.testing.assert_allclose(dist, b.center_mm, rtol=1e-7)


def test_one_crank_turn_brings_every_part_back(mech):
    m, _ = mech
    poses = simulate(m, np.array([0.0, 2 * np.pi]))
    worst = 0.0
    for pid, a in poses.part_angle.items():
        worst = max(worst, abs(np.degrees(np.angle(np.exp(1j * (a[1] - a[0]))))))
    for lid, a in poses.link_angle.items():
        worst = max(worst, abs(np.degrees(np.angle(np.exp(1j * (a[1] - a[0]))))))
    assert worst < 0.01
    for pid, c in poses.part_center.items():
        np.testing.assert_allclose(c[1], c[0], atol=1e-6)


def test_links_replay_the_fit(mech):
    m, fit = mech
    n = fit.samples
    poses = simulate(m, 2 * np.pi * np.arange(n + 1) / n)
    for cf in fit.chains:
        l1 = poses.link_angle[f"{cf.name}/l1"]
        l2 = poses.link_angle[f"{cf.name}/l2"]
        for bone, model in zip(cf.bones, (l1, l2 - l1)):
            dev = np.degrees(np.abs(np.angle(np.exp(1j * (model - bone.fitted)))))
            assert dev.max() < 0.2, (cf.name, bone.name, dev.max())  # bars cut to 0.01 mm


def test_gear_mesh_and_belt_ratios(mech):
    m, _ = mech
    poses = simulate(m, ANGLES)
    links = poses.link_angle
    for j in m.joints:
        if isinstance(j, (Mesh, BeltDrive)):
            carrier = m.part(j.parent).carrier
            rel_p = np.unwrap(poses.part_angle[j.parent] - links[carrier]) if j.parent in poses.part_angle else None
            if rel_p is None or j.child not in poses.part_angle:
                continue
            rel_c = np.unwrap(poses.part_angle[j.child] - links[m.part(j.child).carrier])
            np.testing.assert_allclose(rel_c - rel_c[0], j.ratio * (rel_p - rel_p[0]), atol=1e-9)


def test_a_loop_is_refused(mech):
    m, _ = mech
    first = next(m.joints_of(Mesh))
    bad = m.replace(joints=tuple(j for j in m.joints if not isinstance(j, Drive)))
    with pytest.raises(CadgenError, match="cannot be propagated"):
        simulate(bad, ANGLES)
    bad2 = m.replace(joints=m.joints + (dataclasses.replace(first, parent="nope"),))
    with pytest.raises(CadgenError, match="unknown part"):
        simulate(bad2, ANGLES)
