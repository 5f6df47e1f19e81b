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

import hashlib
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from solver.geometry import capsule_distance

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


def _smoothed(target: np.ndarray, harmonics: int) -> tuple[np.ndarray, float, float]:
    """The target unwrapped and kept to its first ``harmonics`` terms (what a cam replays), with the RMS and the
    largest error that leaves, degrees."""
    y = np.unwrap(np.asarray(target, dtype=float))
    smooth = truncated(y, harmonics)
    err = (y - smooth)[:-1]
    return smooth, float(np.degrees(np.sqrt(np.mean(err ** 2)))), float(np.degrees(np.max(np.abs(err))))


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
    mu = _pressure_deg(d1, (alpha0 + psi - np.mean(psi[:-1]))[:-1], theta[:-1])
    radius = np.hypot(q[:, 0], q[:, 1])
    return float(mu.max()), float(rho.min()), float(radius.min() - r), float(radius.max() - r)


def _pressure_deg(d1: np.ndarray, arm: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Pressure angle (deg) at each point of a pitch curve of tangent ``d1`` (n, 2): its normal, along which the
    cam pushes, against the roller's direction of travel, across the follower's arm at angle ``arm`` in the
    link's frame, both seen from the cam turned to ``theta``."""
    speed = np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-12)
    ux, uy = -np.sin(arm), np.cos(arm)
    c, s = np.cos(-theta), np.sin(-theta)
    vx, vy = c * ux - s * uy, s * ux + c * uy
    return np.degrees(np.arccos(np.clip(np.abs(-d1[:, 1] * vx + d1[:, 0] * vy) / speed, 0.0, 1.0)))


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
    smooth, rms, worst = _smoothed(target, s.harmonics)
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


# --------------------------------------------------------------------------- the cam module on its parent link
#
# The built module (DESIGN.md section 2's module with crank, coupler and rocker replaced), in the parent link's
# frame: gear D at the origin (the parent's own pivot), gear A at ``(m z_A, 0)``, the joint J at
# ``(link_mm, 0)``. The cam turns with gear A, so its angle relative to the link is what the four-bar's crank's
# would be (the paper's eq. 2). A follower turns on its own axle F, fixed in the link; it carries the roller on
# an arm and a gear of ``z_F`` teeth meshing with a gear of ``z_K`` teeth on J, which is bonded to the child
# link. The follower swings ``z_K / z_F`` times as far as the bone (and the other way), which is what brings the
# pressure angle of a knee's quick flexion under 30 degrees (a 1:1 follower on J cannot: 35-37 degrees at any
# size, benchmarks/bench_modules.py). The roller runs in a closed track (an inner cam and an outer ring glued
# on a back disc), so it is held in contact both ways without a spring.


@dataclass(frozen=True)
class CamModuleSettings:
    """Limits of the cam module's layout.

    Attributes:
        max_pressure_deg: Largest pressure angle allowed.
        roller_mm: Roller (a ball bearing on a pin) radius.
        running_mm: Total clearance of the roller in its track (half on each side).
        wall_mm: Least wood round the track: inside the inner cam (round its axle's hole) and outside the ring.
        curvature_margin_mm: The track's edges' radii of curvature exceed the offset by this.
        ratios: Follower-to-knee gear ratios tried (the knee gear as small as its bond allows).
        min_teeth: Fewest teeth of any gear.
        arm_mm: Follower arm lengths tried.
        samples: Points over one turn.
        harmonics: Fourier terms of the target kept (a smooth outline).
        series_terms: Fourier terms of the follower's angle as a function of the cam's (the kinematic model).
    """

    max_pressure_deg: float = 30.0
    roller_mm: float = 3.0
    running_mm: float = 0.4
    wall_mm: float = 3.0
    curvature_margin_mm: float = 0.5
    ratios: tuple[float, ...] = (1.5, 2.0, 2.5, 3.0)
    min_teeth: int = 14
    arm_mm: tuple[float, ...] = tuple(float(v) for v in range(12, 61, 6))
    samples: int = 180
    harmonics: int = 8
    series_terms: int = 24


@dataclass(frozen=True)
class CamModule:
    """A cam module laid out on its parent link (see the section's comment for the frame).

    Attributes:
        status: See :class:`CamStatus`.
        teeth_a: Gear A (the cam's: the track turns with it).
        teeth_k: The knee gear on J (bonded to the child link).
        teeth_f: The follower's gear.
        follower_mm: The follower's axle F in the link's frame.
        arm_mm: F to the roller's centre.
        series: Follower angle in the link's frame as a function of the cam's angle relative to the link:
            ``(a0, a1, b1, a2, b2, ...)``, ``a0 + sum a_k cos k theta + b_k sin k theta``.
        link0_rad: The child link's angle relative to the parent where the knee gear is at angle 0 (the
            mount's offset; the knee gear at 0 at phase 0), chosen so the swing matches the target on average.
        max_pressure_deg: Largest pressure angle over the turn.
        min_curvature_mm: Smallest radius of curvature of the pitch curve (either side).
        inner_radius_mm: Smallest radius of the inner cam's edge.
        outer_radius_mm: The ring's (and back disc's) outside radius.
        rms_deg, max_deg: What it leaves of the target (the truncation of its spectrum), degrees.
        message: Why not, when the status is not ok.
        ring_pins_mm: The two pins fixing the ring to the back disc, in the cam's frame.
        reduction: Turns of gear D for one of gear A (A has ``reduction`` times D's teeth). A module's input D
            turns ``reduction`` times per cycle relative to its link, so that its link's own swing, which gear A
            turns by as D rolls round it (:func:`cam_angle`), is divided by ``reduction``: a parent that swings
            nearly as fast as the cam turns would all but stop it (a cusp in the track) at one turn.
    """

    status: CamStatus
    teeth_a: int
    teeth_k: int
    teeth_f: int
    follower_mm: tuple[float, float]
    arm_mm: float
    series: tuple[float, ...]
    link0_rad: float
    max_pressure_deg: float
    min_curvature_mm: float
    inner_radius_mm: float
    outer_radius_mm: float
    rms_deg: float
    max_deg: float
    message: str = ""
    ring_pins_mm: tuple[tuple[float, float], ...] = ()
    reduction: int = 1

    @property
    def teeth_d(self) -> int:
        """Gear D's teeth (on the parent's joint, meshing with A)."""
        return self.teeth_a // self.reduction

    def gear_a_mm(self, module_mm: float) -> float:
        """Gear A's distance from gear D (on the link, towards J): the two gears' centre distance."""
        return gear_a_distance_mm(module_mm, self.teeth_a, self.reduction)


def gear_a_distance_mm(module_mm: float, teeth_a: int, reduction: int) -> float:
    """The centre distance of gear A and gear D (``reduction`` times fewer teeth): where the planner puts A, and
    the build (:meth:`CamModule.gear_a_mm`)."""
    return module_mm * (teeth_a // reduction + teeth_a) / 2


def eval_series(series: tuple[float, ...] | np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``a0 + sum a_k cos k theta + b_k sin k theta`` at ``theta``."""
    c = np.asarray(series, dtype=float)
    theta = np.asarray(theta, dtype=float)
    out = np.full(theta.shape, c[0])
    for k in range(1, (c.size - 1) // 2 + 1):
        out = out + c[2 * k - 1] * np.cos(k * theta) + c[2 * k] * np.sin(k * theta)
    return out


def fit_series(theta: np.ndarray, value: np.ndarray, terms: int) -> tuple[float, ...]:
    """The Fourier series (``terms`` harmonics) of a periodic function sampled at monotonic ``theta`` spanning one
    turn (either sense): resampled on a uniform grid by periodic interpolation, then transformed."""
    th = np.asarray(theta, dtype=float)[:-1]
    v = np.asarray(value, dtype=float)[:-1]
    th = np.mod(th, TWO_PI)
    order = np.argsort(th)
    n = 4 * terms + 256
    grid = np.linspace(0.0, TWO_PI, n, endpoint=False)
    u = np.interp(grid, th[order], v[order], period=TWO_PI)
    spec = np.fft.rfft(u) / n
    out = [float(spec[0].real)]
    for k in range(1, terms + 1):
        out += [float(2 * spec[k].real), float(-2 * spec[k].imag)]
    return tuple(out)


def track_pitch_curve(series: tuple[float, ...] | np.ndarray, follower: np.ndarray, arm: float,
                      theta: np.ndarray) -> np.ndarray:
    """The roller centre in the cam's own frame at cam angles ``theta`` (relative to the link), ``(n, 2)``.

    ``follower`` is F relative to the cam's axle A, in the link's frame; the follower's arm points at
    :func:`eval_series` of the cam's angle.
    """
    a = eval_series(series, theta)
    px = follower[0] + arm * np.cos(a)
    py = follower[1] + arm * np.sin(a)
    c, s = np.cos(-theta), np.sin(-theta)
    return np.stack([c * px - s * py, s * px + c * py], axis=1)


def track_figures(series: tuple[float, ...] | np.ndarray, follower: np.ndarray, arm: float, n: int = 720
                  ) -> tuple[float, float, float, float]:
    """(max pressure angle deg, smallest radius of curvature either side, least and most radius) of the pitch
    curve of a track cam over one turn."""
    theta = np.linspace(0.0, TWO_PI, n, endpoint=False)
    q = track_pitch_curve(series, follower, arm, theta)
    mu, rho, rmin, rmax = _curve_figures(q[:, 0], q[:, 1], eval_series(series, theta), theta)
    return float(mu), float(rho), float(rmin), float(rmax)


def _curve_figures(qx: np.ndarray, qy: np.ndarray, arm: np.ndarray, theta: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(max pressure angle deg, smallest radius of curvature either side, least and most radius) of closed pitch
    curves sampled evenly along the last axis (``qx``, ``qy`` in the cam's frame; the follower's arm at angle
    ``arm`` in the link's frame and the cam at ``theta`` at each sample; any leading axes are curves side by
    side, one figure each)."""
    d1x = (np.roll(qx, -1, -1) - np.roll(qx, 1, -1)) / 2
    d1y = (np.roll(qy, -1, -1) - np.roll(qy, 1, -1)) / 2
    d2x = np.roll(qx, -1, -1) - 2 * qx + np.roll(qx, 1, -1)
    d2y = np.roll(qy, -1, -1) - 2 * qy + np.roll(qy, 1, -1)
    speed = np.hypot(d1x, d1y)
    cross = np.abs(d1x * d2y - d1y * d2x)
    rho = np.where(cross > 1e-12, speed ** 3 / np.maximum(cross, 1e-300), np.inf).min(axis=-1)
    # The pressure angle: the curve's normal, along which the cam pushes, against the roller's direction of
    # travel (across the arm), both seen from the turned cam.
    c, s = np.cos(-theta), np.sin(-theta)
    ux, uy = -np.sin(arm), np.cos(arm)
    vx, vy = c * ux - s * uy, s * ux + c * uy
    dot = np.abs(-d1y * vx + d1x * vy) / np.maximum(speed, 1e-12)
    mu = np.degrees(np.arccos(np.clip(dot, 0.0, 1.0))).max(axis=-1)
    radius = np.hypot(qx, qy)
    return mu, rho, radius.min(axis=-1), radius.max(axis=-1)


# The track figures of each follower place, by what they are a function of (the swing, the cam's angle, the
# arms, the mean angles, the axle's distance): one joint is planned on many links and layouts while the cam
# module is chosen and co-designed, and these figures do not depend on either. Bounded: cleared when full.
_FIGURES: dict[tuple[bytes, float], dict[str, np.ndarray]] = {}
_FIGURES_MAX = 8000  # about 11 kB each


def _figures_digest(psi: np.ndarray, theta: np.ndarray, arms: np.ndarray, a0: np.ndarray) -> bytes:
    """What :func:`_figures_batch`'s figures depend on besides the follower axle's distance, as a key."""
    h = hashlib.blake2b(digest_size=16)
    for arr in (psi, theta, arms, a0):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return h.digest()


def _figures_cached(digest: bytes, psi: np.ndarray, theta: np.ndarray, gf: float, arms: np.ndarray,
                    a0: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`_figures_batch`, computed once per process for each input (``digest``: of the others than
    ``gf``, :func:`_figures_digest`)."""
    key = (digest, float(gf))
    fg = _FIGURES.get(key)
    if fg is None:
        if len(_FIGURES) >= _FIGURES_MAX:
            _FIGURES.clear()
        fg = _FIGURES[key] = _figures_batch(psi, theta, gf, arms, a0)
    return fg


def _figures_batch(psi: np.ndarray, theta: np.ndarray, gf: float, arms: np.ndarray, a0: np.ndarray
                   ) -> dict[str, np.ndarray]:
    """:func:`track_figures` for a follower axle ``gf`` from the cam's (on its +x axis), on the sampled follower
    swing ``psi``, for every arm length and mean angle at once (arrays of shape ``(len(arms), len(a0))``), and
    the least distance from the cam's axle to the follower's arm over the turn."""
    a = a0[None, :, None] + psi[None, None, :]  # (1, A, n)
    L = arms[:, None, None]
    px, py = gf + L * np.cos(a), L * np.sin(a)  # (L, A, n), in the link's frame with F on +x
    # The arm (F to the roller) against the cam's axle at the origin: the closest point of each segment.
    dx, dy = px - gf, py
    u = np.clip(-(gf * dx) / np.maximum(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
    arm_gap = np.hypot(gf + u * dx, u * dy).min(axis=-1)
    c, s = np.cos(-theta), np.sin(-theta)
    mu, rho, rmin, rmax = _curve_figures(c * px - s * py, s * px + c * py, a, theta)
    return {"mu": mu, "rho": rho, "rmin": rmin, "rmax": rmax, "arm_gap": arm_gap}


@dataclass(frozen=True)
class CamRoom:
    """What the parts round the cam module take (radii, mm), for its layout.

    Attributes:
        axle_mm: Diameter of the axles A, F and J.
        hub_mm: Outside diameter of what stands on D's axle in the follower's layer (its collar).
        spacer_mm: Outside diameter of what stands on axle A in the follower's layer (a sleeve).
        joint_mm: Outside radius of the child link plate's hub round J (it shares the track's layer).
        bond_mm: How far from J the knee gear's wood must reach inside its root circle (its bond pins and the
            wood round them).
        pin_room_mm: Width of ring a pin fixing it to the back disc needs (its hole and the wood either side).
        bar_mm: Width of the follower's arm.
        clearance_mm: Least room between parts in relative motion.
        plate_mm: Half the width of the child link's plate, which shares the track's layer and sweeps past it
            as the joint flexes.
        stop_mm: Outside diameter of the larger stop on an axle's end (a collar or a push-on retainer).
    """

    axle_mm: float = 5.0
    hub_mm: float = 10.0
    spacer_mm: float = 7.0
    joint_mm: float = 11.0
    bond_mm: float = 11.2
    pin_room_mm: float = 8.4
    bar_mm: float = 8.0
    clearance_mm: float = 1.0
    plate_mm: float = 9.0
    stop_mm: float = 11.0


def plan_cam_module(target: np.ndarray, cam_angle: np.ndarray, link_mm: float, module_mm: float,
                    room: CamRoom | None = None, settings: CamModuleSettings | None = None,
                    child_mm: float | None = None,
                    carried: tuple[tuple[float, float, float, float, float, float], ...] = (),
                    under: tuple[tuple[float, float, float], ...] = (), reduction: int = 1) -> CamModule:
    """The smallest cam module that replays ``target`` on a parent link of length ``link_mm``.

    Layers along the axles (DESIGN.md's module, crank, coupler and rocker replaced): gears D and A; the follower
    (its gear and arm) and the knee gear K; the track (inner cam and ring, on A) beside the child link's plate
    (bonded on K); the back disc. Axle F ends under the track, D's axle in the follower's layer, so the track
    sweeps over both; J's axle reaches through the track to the link plate, so the ring must clear the plate's
    hub.

    Args:
        target: Bone angle relative to the parent over one cycle, radians (the last sample closes it).
        cam_angle: The cam's angle relative to the link at the same phases, without its own start
            (``2 pi m t`` plus the parent's turn since phase 0; it must turn once, one way).
        link_mm: The parent link's length, D to J.
        module_mm: Gear module.
        room: What the parts round it take.
        settings: Limits and search ranges.
        child_mm: The child link's length: its plate, in the track's layer, must clear the track however far
            the joint flexes (None: not checked).
        carried: What the child link carries in the back disc's layer, as bars ``(x0, y0, r0, x1, y1, r1)``
            in its frame (J at the origin, the link along +x): on a root cam, the next module's gears D and A
            and its axles. The track and the back disc keep clear of them however far the joint flexes.
        under: What stands under the child link's plate in the follower's layer, as circles ``(x, y, r)`` in the
            child's frame: on a root cam, the stops on the ends of the next module's axles. The follower (its
            gear, and its arm out to the roller's pin as a disc round F) keeps clear of them over the swing.
        reduction: Gear A has this many times gear D's teeth (``cam_angle`` made with the same).

    Returns:
        The module; its status says why not when no layout met the limits.
    """
    s = settings or CamModuleSettings()
    rm = room or CamRoom()
    c = rm.clearance_mm
    smooth, rms, worst = _smoothed(target, s.harmonics)
    n = s.samples
    ca = np.asarray(cam_angle, dtype=float)
    span = float(ca[-1] - ca[0])
    # The cam's angle is a ramp (its turns) plus its link's periodic swing: resample the swing, keep the ramp.
    u_in, u = np.linspace(0.0, 1.0, ca.size), np.linspace(0.0, 1.0, n + 1)
    theta = (ca[0] + span * u + _resample(ca - ca[0] - span * u_in, n))[:-1]
    knee = _resample(smooth, n)[:-1]
    step = np.diff(np.append(theta, theta[0] + span))
    if abs(abs(span) - TWO_PI) > 1e-6 or not (np.all(step > 0) or np.all(step < 0)):
        return CamModule(CamStatus.INPUT_REVERSES, 0, 0, 0, (0.0, 0.0), 0.0, (), 0.0, math.inf, 0.0, 0.0, 0.0,
                         rms, worst, "the cam would not turn once, one way, per cycle relative to its link "
                                     "(the module turns more than once, or its parent swings faster than it turns)")
    off = s.roller_mm + s.running_mm / 2  # pitch curve to either edge of the track
    arms = np.asarray(s.arm_mm, dtype=float)
    a0s = np.radians(np.arange(0.0, 360.0, 12.0))
    found: list[tuple[float, dict[str, Any]]] = []
    near = math.inf
    gfs = np.arange(14.0, link_mm, 3.0)
    z_k = max(s.min_teeth, math.ceil(2 * (rm.bond_mm + 1.25 * module_mm) / module_mm))
    pairs = [(z_k, max(s.min_teeth, round(r * z_k))) for r in s.ratios]
    # Gear D as small as the smallest gear allows, gear A ``reduction`` times its size, A at their centre distance.
    teeth_a = [reduction * z for z in range(s.min_teeth, int(2 * link_mm / (module_mm * (1 + reduction))) + 1)]
    # The search samples the turn coarsely; the chosen layout is measured finely, so keep a margin.
    mu_max = s.max_pressure_deg - 1.0
    if child_mm is not None:
        # The child plate as it is cut (the hull of its hub at J and its far end), swept over the knee's swing
        # and 3 deg beyond each way (the swing as built strays that far from its smoothed target at sharp turns).
        flex = np.concatenate([knee, knee - math.radians(3.0), knee + math.radians(3.0)])
        plate_end = child_mm * np.stack([np.cos(flex), np.sin(flex)], axis=1)
        plate_hub = np.zeros_like(plate_end)
        cf, sf = np.cos(flex), np.sin(flex)
        # (the stops under the child's plate, in this frame, J at (link_mm, 0))
        stops = [(link_mm + cf * x - sf * y, sf * x + cf * y, r) for x, y, r in under]
        if stops:  # as arrays (stop, sample), for the follower's gap to them at each place tried
            stop_x, stop_y = np.stack([x for x, _, _ in stops]), np.stack([y for _, y, _ in stops])
            stop_r = np.array([r for _, _, r in stops])[:, None]
        bars = [(np.stack([cf * x0 - sf * y0, sf * x0 + cf * y0], axis=1), r0,
                 np.stack([cf * x1 - sf * y1, sf * x1 + cf * y1], axis=1), r1) for x0, y0, r0, x1, y1, r1 in carried]
    for z_k, z_f in pairs:
        mesh = module_mm * (z_k + z_f) / 2
        tip_k, tip_f = module_mm * (z_k / 2 + 1), module_mm * (z_f / 2 + 1)
        # The follower swings the other way from the bone, z_K / z_F as far (an external mesh).
        psi = -(knee - float(np.mean(knee))) * z_k / z_f
        # The roller's pin goes through the follower: in its gear's body or out past its teeth, with wood round
        # its hole either way (not among the teeth).
        root_f = module_mm * (z_f / 2 - 1.25)
        arm_ok = ((arms >= tip_f + rm.pin_room_mm / 2) | (arms <= root_f - rm.pin_room_mm / 2))[:, None]
        figs = {}
        digest = _figures_digest(psi, theta, arms, a0s)  # (the same for every follower axle tried)
        for gf in gfs:
            fg = _figures_cached(digest, psi, theta, float(gf), arms, a0s)
            outer = fg["rmax"] + off + s.wall_mm
            ok = (arm_ok & (fg["mu"] <= mu_max) & (fg["rho"] >= off + s.curvature_margin_mm)
                  & (fg["rmin"] - off >= rm.axle_mm / 2 + s.wall_mm)
                  & (fg["arm_gap"] >= rm.spacer_mm / 2 + rm.bar_mm / 2 + c))
            near = min(near, float(fg["mu"].min()))
            if ok.any():
                figs[float(gf)] = (np.where(ok, outer, np.inf), fg)
        for z_a in teeth_a:
            z_d = z_a // reduction
            xa = gear_a_distance_mm(module_mm, z_a, reduction)
            g_aj = link_mm - xa
            tip_a = module_mm * (z_a / 2 + 1)
            # Gear A's tip clears J's axle (the gears' layer), K's tip A's spacer (the follower's). (Axle F, below,
            # passes the gears' layer too: gear D's and A's tips keep clear of it.)
            if g_aj < max(tip_a + rm.axle_mm / 2, tip_k + rm.spacer_mm / 2) + c:
                continue
            # The track's room round A: clear of the child plate's hub at J, and of the plate itself as the
            # joint flexes back towards A (a run's knee: seen 2 mm into the ring on longer thighs).
            room_a = g_aj - rm.joint_mm - c
            if child_mm is not None:
                a_at = np.broadcast_to(np.array([-g_aj, 0.0]), plate_end.shape)  # A seen from J
                room_a = min(room_a, float(np.min(capsule_distance(a_at, plate_hub, plate_end, rm.joint_mm,
                                                                   rm.plate_mm))) - c)
                for p0, r0, p1, r1 in bars:
                    room_a = min(room_a, float(np.min(capsule_distance(a_at, p0, p1, r0, r1))) - c)
            for gf, (outer, fg) in figs.items():
                # F where it meshes with K and lies gf from A: two mirror places.
                cosb = (gf * gf + g_aj * g_aj - mesh * mesh) / (2 * gf * g_aj)
                if abs(cosb) > 1.0:
                    continue
                for beta in (math.acos(cosb), -math.acos(cosb)):
                    fx, fy = xa + gf * math.cos(beta), gf * math.sin(beta)
                    if (math.hypot(fx, fy) < tip_f + rm.hub_mm / 2 + c or gf < tip_f + rm.spacer_mm / 2 + c
                            or gf < tip_a + rm.axle_mm / 2 + c
                            or math.hypot(fx, fy) < module_mm * (z_d / 2 + 1) + rm.axle_mm / 2 + c):
                        continue
                    fit = np.where(outer <= room_a, outer, np.inf)
                    if child_mm is not None and stops:
                        # The follower turns in their layer: its gear, and its arm (a disc round F as far as the
                        # roller's pin and its boss), clear of each stop wherever the joint has it.
                        gap_u = float(np.min(np.hypot(fx - stop_x, fy - stop_y) - stop_r)) - c
                        if gap_u < tip_f:
                            continue
                        fit = np.where((arms + rm.pin_room_mm / 2 <= gap_u)[:, None], fit, np.inf)
                    if not np.isfinite(fit).any():
                        continue
                    i, k = np.unravel_index(int(np.argmin(fit)), fit.shape)
                    score = float(fit[i, k]) + 0.01 * float(fg["mu"][i, k])
                    found.append((score, {"z_k": z_k, "z_f": z_f, "z_a": z_a, "xa": xa, "f": (fx, fy), "beta": beta,
                                          "arm": float(arms[i]), "a0": float(a0s[k]), "psi": psi,
                                          "room": room_a}))
    # The smallest that also has room for the ring's two pins (the ring may grow for them).
    for _score, b in sorted(found, key=lambda it: it[0])[:40]:
        # The follower's angle (in the link's frame) as a function of the cam's, known at each phase, as a series.
        follow = b["beta"] + b["a0"] + b["psi"]
        series = fit_series(np.append(theta, theta[0] + span), np.append(follow, follow[0]), s.series_terms)
        f_rel = np.array([b["f"][0] - b["xa"], b["f"][1]])
        mu, rho, rmin, rmax = track_figures(series, f_rel, b["arm"])
        path = track_pitch_curve(series, f_rel, b["arm"], np.linspace(0.0, TWO_PI, 720, endpoint=False))
        pins, outer = ring_pin_spots(path, off, rmax + off + s.wall_mm, rm.pin_room_mm)
        if outer > b["room"]:
            continue
        # The child link turns z_F / z_K as far as the follower, the other way, from where it is mounted at phase
        # 0. Mounted at the target's start, any error of the series there would shift the whole swing (seen:
        # 2.9 deg, a run's knee): mount it where the swing matches the target on average.
        fol = eval_series(series, theta)
        link0 = float(np.mean(knee + b["z_f"] / b["z_k"] * (fol - fol[0])))
        return CamModule(CamStatus.OK, b["z_a"], b["z_k"], b["z_f"], (float(b["f"][0]), float(b["f"][1])), b["arm"],
                         series, link0, mu, rho, rmin - off, outer, rms, worst, ring_pins_mm=pins, reduction=reduction)
    return CamModule(CamStatus.NO_GEOMETRY, 0, 0, 0, (0.0, 0.0), 0.0, (), 0.0, near, 0.0, 0.0, 0.0, rms, worst,
                     f"no cam module fits a {link_mm:.0f} mm link with the pressure angle under "
                     f"{s.max_pressure_deg:g} deg, a track its roller can follow and room round its axles")


def ring_pin_spots(path: np.ndarray, off: float, radius: float, pin_room: float
                   ) -> tuple[tuple[tuple[float, float], tuple[float, float]], float]:
    """Where two pins fix a track's ring to its back disc, and the ring's outside radius that leaves them room.

    Args:
        path: The roller's path in the cam's frame (n, 2).
        off: Path to the ring's inner edge.
        radius: The ring's outside radius before the pins.
        pin_room: Width of ring a pin needs (its hole and the wood either side).

    Returns:
        The pins' centres (where the ring is widest, at least 40 deg apart: they set its angle) and the radius.
    """
    phi = np.arctan2(path[:, 1], path[:, 0])
    rad = np.hypot(path[:, 0], path[:, 1])
    bins = np.linspace(-math.pi, math.pi, 73)
    edge = np.array([rad[(phi >= a) & (phi < b)].max(initial=0.0) for a, b in zip(bins[:-1], bins[1:])])
    edge = np.maximum(edge, np.roll(edge, 1)) + off  # the ring's inner edge by direction (a bin either side)
    first = int(np.argmin(edge))
    apart = np.abs((np.arange(72) - first + 36) % 72 - 36) >= 8
    second = int(np.argmin(np.where(apart, edge, np.inf)))
    outer = max(radius, float(max(edge[first], edge[second])) + pin_room)
    spots = []
    for i in (first, second):
        a, r = (bins[i] + bins[i + 1]) / 2, (float(edge[i]) + outer) / 2
        spots.append((float(r * math.cos(a)), float(r * math.sin(a))))
    return (spots[0], spots[1]), outer


# Parts a cam module adds over a four-bar module (counted on the walker's mechanisms, 256 and 270 parts with two
# cams): the four-bar's crank B, coupler H, rocker C, their two pivot pins and the coupler's retaining washer (6)
# give way to the back disc, inner cam, ring and the pins between them, the follower, the knee gear, the roller
# and its pin, the follower's axle with its two stops, its spacer washer and its sleeve (13).
PARTS_ADDED = 7


@dataclass(frozen=True)
class CamChoice:
    """Whether a bone gets a cam module, and why.

    Attributes:
        limb, bone: The bone.
        chosen: True when the cam module is built instead of the four-bar.
        fourbar_rms_deg: What the bone's four-bar leaves.
        module: The cam module laid out (its status says why not where none fits).
        reason: One line for the report.
    """

    limb: str
    bone: str
    chosen: bool
    fourbar_rms_deg: float
    module: CamModule | None
    reason: str


def cam_angle(turns: int, parent_turn: np.ndarray, reduction: int = 1) -> np.ndarray:
    """The cam's angle relative to its link over the cycle (eq. 2 without its start): ``turns`` whole turns plus
    the parent link's own turn since phase 0, divided by ``reduction`` (gear A ``reduction`` times gear D's size:
    D turns ``reduction`` times as fast, and A, rolling round it, takes that much less of the link's swing)."""
    n = parent_turn.size - 1
    return TWO_PI * turns * np.linspace(0.0, 1.0, n + 1) + (parent_turn - parent_turn[0]) / reduction


def cam_motion(m: CamModule, turns: int, parent_turn: np.ndarray) -> np.ndarray:
    """The child link's angle relative to the parent that cam module ``m`` makes at the phases of
    ``parent_turn`` (the planner's frame): where it is mounted, turned ``z_F / z_K`` as far as the follower, the
    other way."""
    theta = cam_angle(1 if turns > 0 else -1, parent_turn, m.reduction)
    fol = eval_series(m.series, theta)
    return m.link0_rad - m.teeth_f / m.teeth_k * (fol - fol[0])


def choose_cam(limb: str, bone: str, target: np.ndarray, fourbar_rms_deg: float, turns: int,
               parent_turn: np.ndarray, link_mm: float, module_mm: float, parts_per_degree: float,
               room: CamRoom | None = None, settings: CamModuleSettings | None = None,
               child_mm: float | None = None,
               carried: tuple[tuple[float, float, float, float, float, float], ...] = (),
               under: tuple[tuple[float, float, float], ...] = (), reductions: tuple[int, ...] = (1,)
               ) -> CamChoice:
    """A cam module for a bone where the error it saves is worth the parts it adds.

    Args:
        limb, bone: The bone.
        target: Its angle relative to the parent over one cycle, radians.
        fourbar_rms_deg: What its four-bar module leaves.
        turns: The four-bar module's turns per cycle relative to the parent (a cam turns once, in its sense).
        parent_turn: The parent link's angle over the cycle (its fitted motion).
        link_mm: The parent link's length.
        module_mm: Gear module.
        parts_per_degree: Parts one degree of RMS error saved is worth.
        room, settings, child_mm, carried, under: See :func:`plan_cam_module`.
        reductions: Gear A to gear D ratios to try, in order, the first that fits kept (:attr:`CamModule.reduction`;
            a module's input then turns that many times per cycle: its belt is chosen again). Empty: none (the
            module's turns are fixed at a speed no cam is planned for).
    """
    # A cam turns once per cycle: a module the four-bar fit turns otherwise is retimed (its belt's pulleys chosen
    # again by the layout, :func:`solver.mechanism.build.with_cams`), in the same sense.
    sign = 1 if turns > 0 else -1
    tried: list[CamModule] = []
    for r in reductions:
        m = plan_cam_module(target, cam_angle(sign, parent_turn, r), link_mm, module_mm, room, settings, child_mm,
                            carried, under, reduction=r)
        tried.append(m)
        if m.status is CamStatus.OK:
            break
    if not tried:
        return CamChoice(limb, bone, False, fourbar_rms_deg, None,
                         f"its module turns {abs(turns)} times per cycle, and no cam is planned for that speed here")
    if m.status is not CamStatus.OK:
        # Where one ratio found no room (a longer link may give it some) say that; else the first's reason.
        m = next((q for q in tried if q.status is CamStatus.NO_GEOMETRY), tried[0])
        why = m.message if len(tried) == 1 else \
            f"{m.message} (gear A {' and '.join(str(r) for r in reductions)} times gear D's size tried)"
        return CamChoice(limb, bone, False, fourbar_rms_deg, m, why)
    through = f", through gears D {m.teeth_d} : A {m.teeth_a}" if m.reduction > 1 else ""
    gain = fourbar_rms_deg - m.rms_deg
    worth = gain * parts_per_degree
    if worth <= PARTS_ADDED:
        return CamChoice(limb, bone, False, fourbar_rms_deg, m,
                         f"a cam would save {gain:.2f} deg RMS, worth {worth:.1f} parts at {parts_per_degree:g} a "
                         f"degree: less than the {PARTS_ADDED} it adds")
    return CamChoice(limb, bone, True, fourbar_rms_deg, m,
                     f"a cam saves {gain:.2f} deg RMS ({fourbar_rms_deg:.2f} -> {m.rms_deg:.2f}){through}, worth "
                     f"{worth:.1f} parts at {parts_per_degree:g} a degree, for the {PARTS_ADDED} it adds")
