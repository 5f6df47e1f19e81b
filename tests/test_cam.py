"""The cam module's synthesis (solver side): pressure angle and curvature read off known cases, the limits
honoured, and the walker's knees, which one four-bar cannot replay, within a degree by a cam through a 3:1
gear pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import clip_path
from solver.analysis import analyze
from solver.bvh import read_bvh
from solver.cam import CamSettings, CamStatus, cam_figures, design_cam, pitch_curve, truncated

N = 720
T = np.linspace(0.0, 1.0, N + 1)


@pytest.mark.parametrize("alpha_deg", [120.0, 90.0, 150.0, 200.0])
def test_a_dwell_is_a_circle_with_the_pressure_angle_of_its_arm(alpha_deg):
    """A still follower: the pitch curve is a circle round the cam's axle; the cam pushes radially, the roller
    would move across its arm, so the pressure angle is the angle between those two (0 with the arm tangent to
    the circle: cos alpha = -L / g)."""
    g, L, a = 30.0, 15.0, math.radians(alpha_deg)
    psi, theta = np.zeros(N + 1), 2 * np.pi * T
    mu, rho, base, outer = cam_figures(psi, theta, g, L, a, 3.0)
    roller = np.array([g + L * math.cos(a), L * math.sin(a)])
    radius = float(np.hypot(*roller))
    travel = np.array([-math.sin(a), math.cos(a)])
    expect = math.degrees(math.acos(abs(float(roller @ travel)) / radius))
    assert mu == pytest.approx(expect, abs=0.05)
    assert rho == pytest.approx(radius, rel=1e-3)
    assert base == pytest.approx(radius - 3.0, abs=1e-6) and outer == pytest.approx(radius - 3.0, abs=1e-6)
    if alpha_deg == 120.0:
        assert mu == pytest.approx(0.0, abs=0.05)


def test_the_pitch_curve_turns_back_into_the_follower():
    """Turned by the cam's angle, the pitch curve is the roller centre: J plus the arm at the follower angle."""
    psi = 0.3 * np.sin(2 * np.pi * T)
    theta = 0.4 + 2 * np.pi * T
    p = pitch_curve(psi, theta, 40.0, 20.0, 2.0)
    c, s = np.cos(theta), np.sin(theta)
    back = np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=1)
    a = 2.0 + psi - np.mean(psi[:-1])
    assert back == pytest.approx(np.stack([40.0 + 20.0 * np.cos(a), 20.0 * np.sin(a)], axis=1), abs=1e-9)


def _double_flex() -> np.ndarray:
    return 0.5 * np.sin(2 * np.pi * T) + 0.4 * np.sin(4 * np.pi * T + 1.0)


def test_a_double_flex_is_replayed_and_the_limits_hold():
    d = design_cam(_double_flex(), np.zeros(N + 1), 1, ratio=3.0)
    s = CamSettings()
    assert d.status is CamStatus.OK, d
    assert d.rms_deg < 0.01  # two harmonics: the truncation to 8 keeps them exactly
    assert d.max_pressure_deg <= s.max_pressure_deg
    assert d.min_curvature_mm >= s.roller_mm + s.curvature_margin_mm
    assert d.base_radius_mm >= s.min_hub_mm
    # Re-measured from the design's own geometry, the figures are the ones reported.
    mu, rho, base, outer = cam_figures(_double_flex() / 3.0, 2 * np.pi * T, d.ground_mm, d.arm_mm, d.alpha0_rad,
                                       d.roller_mm)
    assert (mu, base, outer) == pytest.approx((d.max_pressure_deg, d.base_radius_mm, d.outer_radius_mm), abs=1e-6)


def test_a_cam_that_cannot_meet_the_limits_says_so():
    # 1:1, with only short centre distances to try: the swing is too fast for 30 deg.
    s = CamSettings(ground_mm=(30.0,), arm_mm=(20.0,))
    d = design_cam(3.0 * _double_flex(), np.zeros(N + 1), 1, settings=s)
    assert d.status is CamStatus.NO_GEOMETRY and "pressure angle" in d.message
    assert d.max_pressure_deg > s.max_pressure_deg


def test_a_parent_that_outruns_the_cam_is_refused():
    parent = 1.5 * np.sin(2 * np.pi * T)  # up to 3 pi rad per cycle: faster than the cam's 2 pi
    d = design_cam(_double_flex(), parent, 1)
    assert d.status is CamStatus.INPUT_REVERSES and "reverse" in d.message


def test_truncation_keeps_the_low_harmonics():
    y = 0.3 + 0.2 * np.sin(2 * np.pi * T) + 0.05 * np.sin(2 * np.pi * 20 * T)
    assert truncated(y, 8) == pytest.approx(0.3 + 0.2 * np.sin(2 * np.pi * T), abs=1e-9)


def test_the_walker_knees_need_the_gear_pair_and_then_come_within_a_degree():
    """07_01's shins (one four-bar leaves 7-8 deg RMS in the solve): a cam driving the knee directly needs a
    pressure angle above 30 deg at every size searched; through a 3:1 gear pair a cam under 30 mm in radius
    replays them to about 1 deg RMS."""
    from solver.motion import fit_motion

    fit = fit_motion(analyze(read_bvh(clip_path("07_01"))), workers=1)
    for name in ("left_leg", "right_leg"):
        thigh, shin = fit.chain(name).bones
        sense = 1 if shin.module.turns > 0 else -1
        parent = thigh.fitted - thigh.fitted[0]
        direct = design_cam(shin.target, parent, sense)
        assert direct.status is CamStatus.NO_GEOMETRY
        geared = design_cam(shin.target, parent, sense, ratio=3.0)
        assert geared.status is CamStatus.OK, geared
        assert geared.rms_deg < 1.5 < shin.rms_deg and geared.outer_radius_mm < 30.0


def test_the_track_figures_cache_changes_no_plan():
    """The planner keeps each follower place's track figures per process, keyed by what they are computed
    from: a knee planned after another (the same cam angle, another swing) is the knee planned afresh. (Keyed
    without the swing, the second plan reuses the first's figures and differs.)"""
    import dataclasses

    from solver import cam

    t = np.linspace(0.0, 1.0, 121)
    turn = 2 * math.pi * t
    first = 0.9 + 0.45 * np.sin(2 * math.pi * t) + 0.2 * np.sin(4 * math.pi * t + 1.0)
    second = 0.8 + 0.3 * np.sin(2 * math.pi * t + 0.5) + 0.25 * np.sin(4 * math.pi * t)
    cam._FIGURES.clear()
    fresh = cam.plan_cam_module(second, turn, 100.0, 1.75)
    cam._FIGURES.clear()
    cam.plan_cam_module(first, turn, 100.0, 1.75)
    filled = len(cam._FIGURES)
    after = cam.plan_cam_module(second, turn, 100.0, 1.75)
    assert fresh.status is CamStatus.OK and filled > 0
    assert dataclasses.astuple(after) == dataclasses.astuple(fresh)
    assert len(cam._FIGURES) > filled
