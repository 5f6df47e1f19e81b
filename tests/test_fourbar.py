"""Four-bar kinematics: closure, full crank turn, periodicity, Freudenstein, constraints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from solver.fourbar import (
    FourBar,
    arccos_margin,
    assembly_margins,
    coupler_length,
    freudenstein,
    grashof_margins,
    output_angle,
    transmission_angle,
    transmission_extremes,
)

THETA = np.linspace(0, 2 * np.pi, 361)


def crank_rockers():
    """Random crank-rocker linkages (b shortest, Grashof), ground 1."""
    return st.tuples(
        st.floats(0.05, 0.6), st.floats(0.2, 3.0), st.floats(0.2, 3.0), st.sampled_from([1, -1])
    ).filter(lambda p: np.all(grashof_margins(p[0], p[1], 1.0, p[2]) > 1e-3))


@settings(max_examples=200, deadline=None)
@given(crank_rockers())
def test_bar_lengths_constant_over_a_turn(p):
    b, c, h, branch = p
    phi = output_angle(THETA, b, c, 1.0, h, branch)
    crank = b * np.stack([np.cos(THETA), np.sin(THETA)], axis=1)
    rocker = np.array([1.0, 0.0]) + c * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    np.testing.assert_allclose(np.linalg.norm(rocker - crank, axis=1), h, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(crank, axis=1), b, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(rocker - [1.0, 0.0], axis=1), c, rtol=1e-12)


@settings(max_examples=200, deadline=None)
@given(crank_rockers())
def test_crank_turns_fully_and_output_rocks(p):
    b, c, h, _ = p
    # The arccos domain holds at every crank angle: the crank turns all the way round.
    assert np.all(arccos_margin(THETA, b, c, 1.0, h) >= -1e-12)
    assert np.all(assembly_margins(b, c, 1.0, h) >= -1e-12)
    phi = np.unwrap(output_angle(THETA, b, c, 1.0, h, 1))
    assert np.ptp(phi) < np.pi  # a rocker, not a second crank


@settings(max_examples=100, deadline=None)
@given(crank_rockers(), st.floats(-10, 10))
def test_phi_is_periodic_in_theta(p, theta):
    b, c, h, branch = p
    a = output_angle(theta, b, c, 1.0, h, branch)
    z = output_angle(theta + 2 * np.pi, b, c, 1.0, h, branch)
    assert abs(math.remainder(float(a - z), 2 * math.pi)) < 1e-9


def test_mirror_is_the_other_branch():
    b, c, h = 0.3, 0.9, 1.1
    np.testing.assert_allclose(output_angle(THETA, b, c, 1.0, h, -1), -output_angle(-THETA, b, c, 1.0, h, 1),
                               atol=1e-12)


def test_coupler_length_closes_the_linkage():
    b, c, g = 0.4, 0.8, 1.2
    h = coupler_length(b, c, g, 0.7, 2.0)
    phi = output_angle(0.7, b, c, g, h, 1)
    phi2 = output_angle(0.7, b, c, g, h, -1)
    assert min(abs(math.remainder(float(phi) - 2.0, 2 * math.pi)), abs(math.remainder(float(phi2) - 2.0, 2 * math.pi))) < 1e-9


def test_not_grashof_is_flagged():
    assert not FourBar(1.0, 0.5, 1.0, 0.7).is_crank_rocker()  # crank longest
    assert not FourBar(0.3, 0.4, 1.0, 0.4).is_crank_rocker()  # s + l > p + q
    assert FourBar(0.3, 0.9, 1.0, 1.1).is_crank_rocker()
    # Outside Grashof the arccos domain fails somewhere.
    assert np.min(arccos_margin(THETA, 0.3, 0.4, 1.0, 0.4)) < 0


@settings(max_examples=100, deadline=None)
@given(crank_rockers(), st.floats(0, 2 * np.pi), st.floats(0.5, 2.0), st.floats(0.5, 2.0))
def test_freudenstein_recovers_a_linkage_through_three_positions(p, t0, d1, d2):
    b, c, h, branch = p
    theta = np.array([t0, t0 + d1, t0 + d1 + d2])
    phi = output_angle(theta, b, c, 1.0, h, branch)
    a = np.stack([np.cos(phi), -np.cos(theta), np.ones(3)], axis=1)
    assume(abs(np.linalg.det(a)) > 1e-6)
    fb = freudenstein(theta, phi)
    assert fb is not None
    np.testing.assert_allclose([fb.b, fb.c, fb.h], [b, c, h], rtol=1e-5, atol=1e-6)
    got = fb.phi(theta)
    assert np.max(np.abs(np.angle(np.exp(1j * (got - phi))))) < 1e-6


def test_transmission_extremes_bound_the_angle():
    b, c, h = 0.35, 0.8, 1.05
    mu = transmission_angle(THETA, b, c, 1.0, h)
    ext = np.arccos(transmission_extremes(b, c, 1.0, h))
    assert np.min(mu) == pytest.approx(min(ext), abs=1e-4)
    assert np.max(mu) == pytest.approx(max(ext), abs=1e-4)


def test_scaling_keeps_the_motion():
    fb = FourBar(0.3, 0.9, 1.0, 1.1, -1)
    np.testing.assert_allclose(fb.scaled(37.5).phi(THETA), fb.phi(THETA), atol=1e-12)


def test_coupler_pivot_clearance_is_a_true_minimum():
    from solver.fourbar import coupler_pivot_clearance, output_angle

    b, c, g, h = 1.0, 2.2, 3.0, 2.8
    near = coupler_pivot_clearance(b, c, g, h, 1)
    # Brute force, independently: the distance from J to points along the coupler at many angles.
    theta = np.linspace(0, 2 * np.pi, 4001)
    phi = output_angle(theta, b, c, g, h, 1)
    p = np.stack([b * np.cos(theta), b * np.sin(theta)], axis=1)
    q = np.stack([g + c * np.cos(phi), c * np.sin(phi)], axis=1)
    s = np.linspace(0, 1, 401)
    pts = p[:, None, :] + s[None, :, None] * (q - p)[:, None, :]
    brute = np.linalg.norm(pts - np.array([g, 0.0]), axis=2).min()
    assert near == pytest.approx(brute, abs=2e-3)
    assert 0 < near <= c  # never farther than the rocker's end, which is on the coupler
    assert coupler_pivot_clearance(3 * b, 3 * c, 3 * g, 3 * h, 1) == pytest.approx(3 * near, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.05, 0.6), st.floats(0.5, 2.0), st.floats(0.5, 2.0), st.sampled_from([1, -1]))
def test_output_partials_are_the_derivatives_of_output_angle(b, c, h, branch):
    from solver.fourbar import output_partials

    assume(grashof_margins(b, c, 1.0, h).min() > 0.05)
    theta = np.linspace(0.0, 2 * math.pi, 37)
    phi, d_theta, d_b, d_c, d_h = output_partials(theta, b, c, h, branch)
    assert phi == pytest.approx(output_angle(theta, b, c, 1.0, h, branch), abs=1e-12)
    e = 1e-6

    def diff(f):  # central difference, wrapped (the angle jumps by 2 pi where atan2 does)
        d = f(e) - f(-e)
        return ((d + math.pi) % (2 * math.pi) - math.pi) / (2 * e)

    assert d_theta == pytest.approx(diff(lambda s: output_angle(theta + s, b, c, 1.0, h, branch)), abs=1e-5)
    assert d_b == pytest.approx(diff(lambda s: output_angle(theta, b + s, c, 1.0, h, branch)), abs=1e-5)
    assert d_c == pytest.approx(diff(lambda s: output_angle(theta, b, c + s, 1.0, h, branch)), abs=1e-5)
    assert d_h == pytest.approx(diff(lambda s: output_angle(theta, b, c, 1.0, h + s, branch)), abs=1e-5)
