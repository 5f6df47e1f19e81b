"""A plate cam with an oscillating roller follower: a module that replays any periodic joint angle.

A crank-rocker four-bar at ``m`` whole turns per cycle is nearly one sinusoid (:mod:`solver.harmonics`); a knee
that flexes twice per stride is not. A cam turned once per cycle relative to the joint's parent link, with a
follower arm fixed to the child link pivoting at the joint, makes the child's angle any smooth function of the
cam's angle: the cam's outline is synthesised from the target, not fitted.

Geometry, in the parent link's frame (millimetres): the cam turns about ``O = (0, 0)``; the follower pivots at
the joint ``J = (g, 0)``; its arm, of length ``L``, carries a roller of radius ``r`` at its end, at angle
``alpha(t) = alpha0 + psi(t) - mean(psi)`` from the +x axis, where ``psi`` is the bone angle relative to the parent.
The cam's input angle relative to the parent is the module's: ``theta(t) = theta0 + 2 pi m t + parent_turn(t)`` (the
paper's eq. 2, as :mod:`solver.motion` drives a four-bar). The roller centre, seen from the turning cam, traces the
**pitch curve**; the cam's outline is that curve offset inwards by ``r``.

What makes it buildable (checked, and chosen for, by :func:`design_cam`):

- **Pressure angle** (between the pitch curve's normal, along which the cam pushes, and the roller's direction of
  travel) at most 30 deg over the turn, or the follower jams;
- **curvature**: where the pitch curve is convex its radius of curvature exceeds the roller's radius by a margin,
  or the outline undercuts (loops on itself);
- **smoothness**: the target is the mocap angle truncated to its first ``harmonics`` Fourier terms (mocap noise
  would make a rough outline), and the fidelity reported is against the untruncated target;
- **monotonic input**: the cam must turn one way relative to its link (the parent's swing may not outrun it);
- **contact**: the roller is held on the outline by a spring (a force direction, not modelled here) or a closed
  track; the pressure angle limit applies to both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi


class CamStatus(str, Enum):
    """Outcome of a cam design."""

    OK = "ok"
    NO_GEOMETRY = "no_geometry"  # no searched geometry met the pressure-angle and curvature limits
    INPUT_REVERSES = "input_reverses"  # the parent's swing outruns the cam's turn: no cam can do it


@dataclass(frozen=True)
class CamSettings:
    """Limits and search ranges of the cam design.

    Attributes:
        max_pressure_deg: Largest pressure angle allowed.
        roller_mm: Roller radius (a bushing on a pin, from the catalogue's sizes).
        curvature_margin_mm: The pitch curve's convex radius of curvature must exceed the roller's by this.
        min_hub_mm: The outline keeps at least this radius round the cam's axle (a hub for its D-hole).
        harmonics: Fourier terms of the target kept for a smooth outline.
        ground_mm: Centre distances ``g`` (cam axle to joint) searched.
        arm_mm: Follower arm lengths ``L`` searched.
        samples: Points on the pitch curve over one turn.
    """

    max_pressure_deg: float = 30.0
    roller_mm: float = 4.0
    curvature_margin_mm: float = 1.0
    min_hub_mm: float = 8.0
    harmonics: int = 8
    ground_mm: tuple[float, ...] = tuple(float(v) for v in range(30, 121, 10))
    arm_mm: tuple[float, ...] = tuple(float(v) for v in range(20, 101, 10))
    samples: int = 720


@dataclass(frozen=True)
class CamDesign:
    """A cam and follower for one joint.

    Attributes:
        status: See :class:`CamStatus`.
        turns: Cam turns per cycle relative to the parent link (signed).
        ground_mm: Cam axle to joint.
        arm_mm: Follower arm length.
        alpha0_rad: Follower arm's mean angle from the cam-to-joint line.
        roller_mm: Roller radius.
        max_pressure_deg: Largest pressure angle over the turn.
        min_curvature_mm: Smallest convex radius of curvature of the pitch curve (inf when nowhere convex).
        base_radius_mm: Smallest radius of the outline (roller inside).
        outer_radius_mm: Largest radius of the outline: the cam's size.
        rms_deg: RMS between the target angle and what the cam replays (its truncated target), degrees.
        max_deg: Largest such error.
        message: Why not, when the status is not ok.
    """

    status: CamStatus
    turns: int
    ground_mm: float
    arm_mm: float
    alpha0_rad: float
    roller_mm: float
    max_pressure_deg: float
    min_curvature_mm: float
    base_radius_mm: float
    outer_radius_mm: float
    rms_deg: float
    max_deg: float
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the curvature is null where the curve is nowhere convex)."""
        d = {k: (v.value if isinstance(v, Enum) else v) for k, v in self.__dict__.items()}
        if not math.isfinite(d["min_curvature_mm"]):
            d["min_curvature_mm"] = None
        return d


def truncated(y: np.ndarray, harmonics: int) -> np.ndarray:
    """One cycle of ``y`` (the last sample closes it) kept to its first ``harmonics`` Fourier terms."""
    y = np.asarray(y, dtype=float)
    n = y.size - 1
    spec = np.fft.rfft(y[:-1])
    spec[harmonics + 1:] = 0.0
    out = np.fft.irfft(spec, n)
    return np.append(out, out[0])


def _resample(x: np.ndarray, n: int) -> np.ndarray:
    """A periodic cycle (closing sample included) at ``n`` points over the cycle (Fourier interpolation)."""
    spec = np.fft.rfft(np.asarray(x, dtype=float)[:-1])
    m = x.size - 1
    full = np.zeros(n // 2 + 1, dtype=complex)
    k = min(spec.size, full.size)
    full[:k] = spec[:k] * (n / m)
    out = np.fft.irfft(full, n)
    return np.append(out, out[0])


def pitch_curve(psi: np.ndarray, theta: np.ndarray, g: float, L: float, alpha0: float) -> np.ndarray:
    """The roller centre in the cam's frame, (n, 2), for follower angles ``psi`` at cam angles ``theta``."""
    a = alpha0 + psi - np.mean(psi[:-1])
    rx, ry = g + L * np.cos(a), L * np.sin(a)
    c, s = np.cos(-theta), np.sin(-theta)
    return np.stack([c * rx - s * ry, s * rx + c * ry], axis=1)


def cam_figures(psi: np.ndarray, theta: np.ndarray, g: float, L: float, alpha0: float, r: float
                ) -> tuple[float, float, float, float]:
    """(max pressure angle deg, smallest convex radius of curvature, base radius, outer radius) of a cam."""
    p = pitch_curve(psi, theta, g, L, alpha0)
    # Derivatives over the sample index, periodic (the last sample repeats the first).
    q = p[:-1]
    d1 = (np.roll(q, -1, axis=0) - np.roll(q, 1, axis=0)) / 2.0
    d2 = np.roll(q, -1, axis=0) - 2 * q + np.roll(q, 1, axis=0)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    # The curve runs clockwise round O when the cam turns counter-clockwise: its convex side faces out where
    # its turning has the curve's overall sense.
    area = 0.5 * float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]))
    convex = cross * math.copysign(1.0, area) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(convex, speed ** 3 / np.abs(cross), np.inf)
    # Pressure angle: the normal to the pitch curve against the roller's direction of travel (perpendicular to
    # the arm), both in the cam's frame.
    a = (alpha0 + psi - np.mean(psi[:-1]))[:-1]
    th = theta[:-1]
    ux, uy = -np.sin(a), np.cos(a)
    c, s = np.cos(-th), np.sin(-th)
    vx, vy = c * ux - s * uy, s * ux + c * uy
    nx, ny = -d1[:, 1] / np.maximum(speed, 1e-12), d1[:, 0] / np.maximum(speed, 1e-12)
    mu = np.degrees(np.arccos(np.clip(np.abs(nx * vx + ny * vy), 0.0, 1.0)))
    radius = np.hypot(q[:, 0], q[:, 1])
    return float(mu.max()), float(rho.min()), float(radius.min() - r), float(radius.max() - r)


def design_cam(target: np.ndarray, parent_turn: np.ndarray, turns: int = 1,
               theta0: float = 0.0, settings: CamSettings | None = None, ratio: float = 1.0) -> CamDesign:
    """The smallest cam (outer radius) whose follower replays ``target`` within the limits of ``settings``.

    Args:
        target: Bone angle relative to the parent over one cycle, radians, at evenly spaced phases (the last
            sample closes it).
        parent_turn: The parent link's rotation since phase 0 at those phases (zero for a root module).
        turns: Cam turns per cycle relative to the body (signed; the chain's sense).
        theta0: Cam angle at t = 0 (its outline turns with it; only the drawing depends on it).
        settings: Limits and search ranges.
        ratio: The bone turns ``ratio`` times as far as the follower (a gear pair between them, ``ratio`` > 1
            amplifying): the follower swings ``target / ratio``, which lowers the pressure angle as much.
    """
    s = settings or CamSettings()
    y = np.unwrap(np.asarray(target, dtype=float))
    smooth = truncated(y, s.harmonics)
    err = (y - smooth)[:-1]
    rms = float(np.degrees(np.sqrt(np.mean(err ** 2))))
    worst = float(np.degrees(np.max(np.abs(err))))
    n = s.samples
    theta = theta0 + TWO_PI * turns * np.linspace(0.0, 1.0, n + 1) + _resample(np.asarray(parent_turn, float), n)
    psi = _resample(smooth, n) / ratio
    rate = np.diff(theta)
    if not (np.all(rate > 0) or np.all(rate < 0)):
        return CamDesign(CamStatus.INPUT_REVERSES, turns, 0.0, 0.0, 0.0, s.roller_mm, math.inf, 0.0, 0.0, 0.0,
                         rms, worst, "the parent link swings faster than the cam turns: the cam would reverse")
    best: CamDesign | None = None
    near: tuple[float, CamDesign] | None = None
    for g in s.ground_mm:
        for L in s.arm_mm:
            for alpha0 in np.radians(np.arange(0.0, 360.0, 15.0)):
                mu, rho, base, outer = cam_figures(psi, theta, g, L, float(alpha0), s.roller_mm)
                d = CamDesign(CamStatus.OK, turns, g, L, float(alpha0), s.roller_mm, mu, rho, base, outer, rms, worst)
                if mu <= s.max_pressure_deg and rho >= s.roller_mm + s.curvature_margin_mm and base >= s.min_hub_mm:
                    if best is None or outer < best.outer_radius_mm:
                        best = d
                elif near is None or mu < near[0]:
                    near = (mu, d)
    if best is not None:
        return best
    assert near is not None
    from dataclasses import replace

    return replace(near[1], status=CamStatus.NO_GEOMETRY,
                   message=f"no cam in the searched sizes keeps the pressure angle under {s.max_pressure_deg:g} deg "
                           f"with a convex radius above the roller's and a hub (best: {near[0]:.0f} deg)")
