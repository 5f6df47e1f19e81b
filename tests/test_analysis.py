"""Cycle, planes, bone angles and the planarity score on synthetic and real clips."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLIP_NAMES, clip_path, synthetic_walker

from solver.analysis import (
    AnalysisOptions,
    AnalysisStatus,
    analyze,
    find_cycle,
    planarity_score,
)
from solver.bvh import parse_bvh, read_bvh
from cadgen_base.errors import CycleError


@pytest.fixture(scope="module")
def real():
    return {n: analyze(read_bvh(clip_path(n))) for n in CLIP_NAMES}


def test_synthetic_angles_are_recovered_exactly():
    fps, period = 60.0, 1.0
    a = analyze(parse_bvh(synthetic_walker(period_s=period, fps=fps, cycles=3)))
    assert a.skipped_frames == (0,)
    assert a.cycle.period_frames == 60 and a.cycle.closure_deg < 1e-6
    leg = a.chain("left_leg")
    assert leg.plane == "sagittal" and leg.snap_deg < 1e-6
    t = (a.cycle.start + np.arange(61)) / fps
    w = 2 * np.pi * t / period
    # Positive X rotation swings a hanging bone backward: positive in the sagittal convention.
    # The file holds 6 decimals of a degree, hence 1e-7 rad.
    np.testing.assert_allclose(leg.bones[0].angles, np.radians(30 * np.sin(w)), atol=1e-7)
    np.testing.assert_allclose(leg.bones[1].angles, np.radians(-25 * (1 - np.cos(w))), atol=1e-7)
    assert leg.bones[0].range_deg == pytest.approx(60.0, abs=0.2)
    assert leg.bones[0].dominant_harmonic == 1 and leg.bones[0].dominant_freq_hz == pytest.approx(1.0)
    arm = a.chain("right_arm")
    assert arm.bones[0].range_deg == pytest.approx(40.0, abs=0.2) and not arm.bones[0].fixed
    assert arm.bones[1].fixed and arm.bones[1].range_deg < 1e-6
    assert a.status is AnalysisStatus.OK


def test_reference_frame_does_not_spoil_the_analysis():
    with_t = analyze(parse_bvh(synthetic_walker(tpose_frame=True)))
    without = analyze(parse_bvh(synthetic_walker(tpose_frame=False)))
    assert with_t.skipped_frames == (0,) and without.skipped_frames == ()
    assert with_t.cycle.period_frames == without.cycle.period_frames
    for c1, c2 in zip(with_t.chains, without.chains):
        assert c1.plane == c2.plane
        assert c1.bones[0].range_deg == pytest.approx(c2.bones[0].range_deg, abs=1e-6)
    # Keeping the T-pose would put a whole arm length out of the arm's plane.
    kept = analyze(parse_bvh(synthetic_walker()), AnalysisOptions(skip_reference=False, frames=(0, 60)))
    assert kept.chain("left_arm").out_of_plane > 0.1
    assert with_t.chain("left_arm").out_of_plane < 1e-6


@pytest.mark.parametrize("name,lo,hi", [("07_01", 1.0, 1.15), ("002_01", 1.0, 1.15), ("09_01", 0.68, 0.8),
                                         ("23_15", 1.2, 1.35)])
def test_real_cycles(real, name, lo, hi):
    a = real[name]
    assert a.cycle.source == "auto"
    assert lo <= a.cycle.period_s <= hi
    assert a.cycle.closure_deg < 6.0
    assert 0 not in range(a.cycle.start, a.cycle.end) or a.skipped_frames == ()


def test_hahne_frame0_is_skipped(real):
    for name in ("07_01", "09_01", "23_15"):
        assert real[name].skipped_frames == (0,)


@pytest.mark.parametrize("name", ["07_01", "002_01", "09_01"])
def test_locomotion_limbs_are_sagittal(real, name):
    for chain in real[name].chains:
        assert chain.plane == "sagittal", chain.name
        assert chain.snap_deg < 20
    legs = [b for c in real[name].chains if c.name.endswith("leg") for b in c.bones]
    assert all(40 < b.range_deg < 130 and not b.fixed for b in legs)


def test_jumping_jack_arms_are_coronal(real):
    a = real["23_15"]
    for side in ("left_arm", "right_arm"):
        c = a.chain(side)
        assert c.plane == "coronal"
        assert c.bones[0].range_deg > 140


def test_locomotion_clearly_outscores_the_dance(real):
    dance = real["005_03"]
    assert dance.status is AnalysisStatus.NOT_PERIODIC
    for name in ("07_01", "002_01", "09_01", "23_15"):
        assert real[name].mp > 1.8 * dance.mp, (name, real[name].mp, dance.mp)
        assert real[name].status is AnalysisStatus.OK


def test_planarity_score_is_scale_and_rate_free():
    t = np.linspace(0, 1, 121)
    ang = 0.5 * np.sin(2 * np.pi * t)
    path = np.stack([np.sin(ang), np.zeros_like(t), -np.cos(ang)], axis=1)
    # A smooth out-of-plane wobble (mocap is smooth; white noise would add path length).
    path[:, 1] += 0.02 * np.pi / 2 * np.sin(6 * np.pi * t)
    paths = path[None]
    mp, e, m = planarity_score(paths, 1 / 120)
    # Half the frame rate, same motion: same score within sampling error.
    mp2, _, _ = planarity_score(paths[:, ::2], 1 / 60)
    assert mp2 == pytest.approx(mp, rel=0.05)
    # A perfectly planar path scores far higher than a noisy one.
    flat, _, _ = planarity_score(np.stack([np.sin(ang), np.zeros_like(t), -np.cos(ang)], axis=1)[None], 1 / 120)
    assert flat > 2.5 * mp
    assert e == pytest.approx(0.02, rel=0.1)  # mean |sin| is 2/pi


def test_find_cycle_on_a_pure_sine():
    fps = 100.0
    t = np.arange(400) / fps
    x = np.stack([np.sin(2 * np.pi * t / 1.25), np.cos(2 * np.pi * t / 1.25 + 0.3)])
    c = find_cycle(x, 1 / fps, 1)
    assert c is not None and c.period_frames == 125 and c.closure_deg < 0.1


def test_given_frames_override(real):
    a = analyze(read_bvh(clip_path("07_01")), AnalysisOptions(frames=(10, 140)))
    assert (a.cycle.start, a.cycle.end, a.cycle.source) == (10, 140, "design")
    assert a.chain("left_leg").bones[0].angles.size == 131
    with pytest.raises(CycleError, match="motion.frames"):
        analyze(read_bvh(clip_path("07_01")), AnalysisOptions(frames=(100, 40), source="d.json"))


def test_fixed_threshold_setting():
    clip = parse_bvh(synthetic_walker())
    a = analyze(clip, AnalysisOptions(fixed_threshold_rad=np.radians(45)))
    assert a.chain("left_arm").bones[0].fixed  # 40 deg < 45 deg
    assert not a.chain("left_leg").bones[0].fixed  # 60 deg


def test_still_clip_is_no_motion():
    text = synthetic_walker(thigh_amp_deg=0, knee_amp_deg=0, arm_amp_deg=0, tpose_frame=False)
    a = analyze(parse_bvh(text), AnalysisOptions(frames=(0, 30)))
    assert a.status is AnalysisStatus.NO_MOTION


def test_analysis_is_unit_free():
    """Inches to centimetres: every offset and root position times 2.54, same Mp and angles."""
    import re

    text = clip_path("09_01").read_text()
    head, motion = text.split("MOTION")
    head = re.sub(r"OFFSET\s+(\S+)\s+(\S+)\s+(\S+)",
                  lambda m: "OFFSET " + " ".join(f"{2.54 * float(v):.9g}" for v in m.groups()), head)
    lines = motion.strip().splitlines()
    rows = []
    for ln in lines[2:]:
        v = ln.split()
        rows.append(" ".join([f"{2.54 * float(x):.9g}" for x in v[:3]] + v[3:]))
    scaled = analyze(parse_bvh(head + "MOTION\n" + "\n".join(lines[:2] + rows) + "\n"))
    base = analyze(parse_bvh(text))
    assert (scaled.cycle.start, scaled.cycle.end) == (base.cycle.start, base.cycle.end)
    assert scaled.cycle.closure_deg == pytest.approx(base.cycle.closure_deg, rel=1e-9)
    assert scaled.mp == pytest.approx(base.mp, rel=1e-6)
    for a, b in zip(scaled.chains, base.chains):
        np.testing.assert_allclose(a.bones[1].angles, b.bones[1].angles, atol=1e-6)


@pytest.mark.parametrize("name", CLIP_NAMES)
def test_fft_autocorrelation_equals_the_direct_sums(name):
    """The O(n log n) lagged correlation is the lag-by-lag formula it replaced, on real clips' bone angles."""
    from solver.analysis import _snapped_angles, lagged_correlation
    from solver.bvh import forward_kinematics
    from solver.skeleton import body_frame, find_limbs

    clip = read_bvh(clip_path(name))
    pose = forward_kinematics(clip)
    limbs = find_limbs(clip, pose)
    x = _snapped_angles(pose, body_frame(clip, pose, limbs), limbs, np.arange(clip.n_frames))
    z = (x - x.mean(axis=1, keepdims=True)) / np.maximum(x.std(axis=1, keepdims=True), 1e-12)
    n = z.shape[1]
    lags = np.arange(3, n - 4)
    direct = np.array([np.mean(z[:, : n - L] * z[:, L:]) / np.mean(
        np.sqrt(np.mean(z[:, : n - L] ** 2, axis=1) * np.mean(z[:, L:] ** 2, axis=1))) for L in lags])
    np.testing.assert_allclose(lagged_correlation(z, lags), direct, rtol=0, atol=1e-12)


def test_motionless_clip_is_a_status_not_nan():
    import json

    text = synthetic_walker(thigh_amp_deg=0, knee_amp_deg=0, arm_amp_deg=0, tpose_frame=False)
    result = analyze(parse_bvh(text, "still.bvh"))
    doc = result.to_dict()
    json.dumps(doc, allow_nan=False)  # strict JSON: an undefined Mp is null, not NaN
    assert doc["mp"] is None and doc["status"] != "ok"
