"""Mocap analysis: reference frames, one motion cycle, limb planes, bone angles, Mp.

The stage of the paper's section 3.2 ("planar approximation") and section 4
(the planarity score), with the points the paper leaves open made definite:

* Bone paths are the bone's end relative to its start joint, expressed in the
  body frame (:class:`~solver.skeleton.BodyFrame`), divided by the bone's mean
  length, so every number below is scale-free.
* The bone angle is ``atan2`` in the snapped plane, unwrapped over time (the
  paper's incremental cosine formula loses the sign). Bone 1 is measured
  against the body (the torso is the automaton's fixed link ``l0``), bone 2
  against bone 1: exactly the angle ``phi_i`` of link ``l_i`` in the frame of
  ``l_{i-1}`` (DESIGN.md section 2).
* In-plane angle conventions, right-handed about the plane normal: sagittal
  (normal = left, zero = down, positive towards backward), coronal (normal =
  forward, zero = down, positive towards left), transverse (normal = up,
  zero = forward, positive towards left).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Literal, Mapping

import numpy as np

from solver.bvh import Clip, Pose, forward_kinematics
from cadgen_base.errors import AnalysisError, CycleError
from cadgen_base.jsonsafe import finite
from solver.skeleton import CHAIN_NAMES, BodyFrame, ChainName, Limb, body_frame, find_limbs

PlaneName = Literal["sagittal", "coronal", "transverse"]
PLANE_NAMES: tuple[PlaneName, ...] = ("sagittal", "coronal", "transverse")
# Body-frame basis (forward, left, up) = (x, y, z): normal, zero direction, 90-degree direction.
_PLANE_BASIS: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {
    "sagittal": (np.array([0.0, 1, 0]), np.array([0.0, 0, -1]), np.array([-1.0, 0, 0])),
    "coronal": (np.array([1.0, 0, 0]), np.array([0.0, 0, -1]), np.array([0.0, 1, 0])),
    "transverse": (np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])),
}
MP_EPSILON = 0.01
DEFAULT_FIXED_THRESHOLD_RAD = 0.35


class AnalysisStatus(str, Enum):
    """Outcome of the analysis."""

    OK = "ok"
    """Every chain found, a cycle found, the motion is planar enough."""
    LOW_PLANARITY = "low_planarity"
    """Mp is below :data:`LOW_MP`: chains move well out of any one plane."""
    NOT_PERIODIC = "not_periodic"
    """No cycle was found; the whole clip was analysed."""
    NO_MOTION = "no_motion"
    """Every bone of every chain is fixed (moves less than the threshold)."""


LOW_MP = 20.0
"""Below this Mp the motion is flagged: the shipped walks and runs score 20-45, the dance 10-13."""


@dataclass(frozen=True)
class AnalysisOptions:
    """Settings of the analysis (all optional; design.json fills them).

    Attributes:
        frames: ``(start, end)`` of the cycle in file frames, end exclusive
            (frame ``end`` is the pose that closes the cycle); ``None`` finds it.
        limbs: ``{chain: (J1, J2, J3)}`` joint names overriding the search.
        planes: ``{chain: plane}`` overriding the snapped plane.
        fixed_threshold_rad: Bones whose range is below this are fixed.
        skip_reference: Drop leading reference/T-pose frames.
        source: File the options came from, for error messages.
    """

    frames: tuple[int, int] | None = None
    limbs: Mapping[str, tuple[str, str, str]] | None = None
    planes: Mapping[str, PlaneName] | None = None
    fixed_threshold_rad: float = DEFAULT_FIXED_THRESHOLD_RAD
    skip_reference: bool = True
    source: str | None = None


@dataclass(frozen=True, eq=False)
class BoneAngles:
    """One bone's planar motion over the cycle.

    Attributes:
        name: ``upper_arm``, ``forearm``, ``thigh`` or ``shin``.
        joint: Name of the joint the bone turns about (J1 or J2).
        length: Mean bone length over the cycle, file units.
        angles: Bone angle relative to its parent, radians, one per cycle
            frame (``period_frames + 1`` values, the last closing the cycle).
        range_rad: Max minus min of ``angles``.
        fixed: True when ``range_rad`` is below the threshold.
        dominant_harmonic: Index ``k >= 1`` of the largest Fourier component
            over the cycle (``k`` oscillations per cycle).
        dominant_freq_hz: ``k / period_s``.
    """

    name: str
    joint: str
    length: float
    angles: np.ndarray
    range_rad: float
    fixed: bool
    dominant_harmonic: int
    dominant_freq_hz: float

    @property
    def range_deg(self) -> float:
        """Range in degrees."""
        return float(np.degrees(self.range_rad))


@dataclass(frozen=True, eq=False)
class ChainAnalysis:
    """One limb's plane, fit and bones.

    Attributes:
        name: Chain name.
        joints: Names of J1, J2, J3.
        limb_source: How the limb was found (``mapping``, ``names``, ``topology``).
        plane: The snapped (or user-given) plane.
        plane_source: ``snapped`` or ``design``.
        normal: Unit normal of the least-squares plane through the joints,
            in body axes (forward, left, up).
        snap_deg: Angle between that plane and the snapped plane.
        residual: RMS distance of the bone paths from the least-squares
            plane, in bone lengths.
        out_of_plane: RMS distance of the paths from the snapped plane through
            the joints, in bone lengths (what the snapping throws away).
        mp: The chain's planarity score (see :func:`planarity_score`).
        bones: The two bones.
        root_position: Mean position of J1 over the cycle in body axes
            (forward, left, up), file units, from the midpoint of the hip
            joints: where the limb hangs on the body.
    """

    name: ChainName
    joints: tuple[str, str, str]
    limb_source: str
    plane: PlaneName
    plane_source: Literal["snapped", "design"]
    normal: np.ndarray
    snap_deg: float
    residual: float
    out_of_plane: float
    mp: float
    bones: tuple[BoneAngles, BoneAngles]
    root_position: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Cycle:
    """One motion cycle of the clip.

    Attributes:
        start: First frame of the cycle (file frame numbers, 0-based).
        end: Frame that closes the cycle (same phase as ``start``); the
            cycle's frames are ``start .. end - 1``.
        period_frames: ``end - start``.
        period_s: ``period_frames * frame_time``.
        closure_deg: RMS over moving bones of the angle difference between
            frame ``end`` and frame ``start``, degrees.
        correlation: Autocorrelation of the limb angles at the period (1 is a
            perfect repeat; ``nan`` when the frames were given).
        source: ``auto`` (found), ``design`` (given) or ``whole`` (no cycle
            found, the whole clip is used).
        searched: File frames ``[first, last)`` the cycle was searched in: from the first to the last
            moment a limb moves (None: given, not searched).
    """

    start: int
    end: int
    period_frames: int
    period_s: float
    closure_deg: float
    correlation: float
    source: Literal["auto", "design", "whole"]
    searched: tuple[int, int] | None = None


@dataclass(frozen=True, eq=False)
class MotionAnalysis:
    """Result of :func:`analyze`.

    Attributes:
        status: See :class:`AnalysisStatus`.
        clip: Path of the clip.
        frames: Frames in the file.
        frame_time: Seconds per frame.
        skipped_frames: Leading reference frames left out (e.g. ``(0,)``).
        cycle: The motion cycle used.
        mp: Planarity score of the clip: the smallest chain score among
            chains that move.
        chains: The four chains, in :data:`CHAIN_NAMES` order.
        body: The body frame over the whole clip.
        warnings: Things a user should know.
    """

    status: AnalysisStatus
    clip: str
    frames: int
    frame_time: float
    skipped_frames: tuple[int, ...]
    cycle: Cycle
    mp: float
    chains: tuple[ChainAnalysis, ...]
    body: BodyFrame = field(repr=False)
    warnings: tuple[str, ...] = ()

    def chain(self, name: str) -> ChainAnalysis:
        """The chain called ``name``."""
        for c in self.chains:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self) -> dict:
        """A JSON-ready summary (the ``cadgen analyze --json`` document).

        Every number is finite: a quantity that is undefined for this clip (Mp of a clip where nothing
        moves, the correlation of a given cycle) is ``null``, and ``status`` says why.
        """
        return finite(self._dict())

    def _dict(self) -> dict:
        return {
            "clip": self.clip,
            "status": self.status.value,
            "frames": self.frames,
            "frame_time": self.frame_time,
            "skipped_frames": list(self.skipped_frames),
            "cycle": {
                "start": self.cycle.start,
                "end": self.cycle.end,
                "period_frames": self.cycle.period_frames,
                "period_s": self.cycle.period_s,
                "closure_deg": self.cycle.closure_deg,
                "correlation": None if np.isnan(self.cycle.correlation) else self.cycle.correlation,
                "source": self.cycle.source,
                "searched": None if self.cycle.searched is None else list(self.cycle.searched),
            },
            "mp": self.mp,
            "chains": [
                {
                    "name": c.name,
                    "joints": list(c.joints),
                    "limb_source": c.limb_source,
                    "plane": c.plane,
                    "plane_source": c.plane_source,
                    "snap_deg": c.snap_deg,
                    "residual": c.residual,
                    "out_of_plane": c.out_of_plane,
                    "mp": c.mp,
                    "root_position": [float(v) for v in c.root_position],
                    "bones": [
                        {
                            "name": b.name,
                            "joint": b.joint,
                            "length": b.length,
                            "range_deg": b.range_deg,
                            "fixed": b.fixed,
                            "dominant_harmonic": b.dominant_harmonic,
                            "dominant_freq_hz": b.dominant_freq_hz,
                        }
                        for b in c.bones
                    ],
                }
                for c in self.chains
            ],
            "warnings": list(self.warnings),
        }


def reference_frames(clip: Clip, pose: Pose, limbs: Mapping[str, Limb]) -> tuple[int, ...]:
    """Leading frames that are a reference or T-pose rather than motion.

    A leading frame is dropped when the jump in limb directions to the next
    frame is more than ten times the clip's median frame-to-frame change and
    more than 0.1 rad: motion is continuous, a prepended pose is not.
    """
    if clip.n_frames < 4:
        return ()
    dirs = []
    for limb in limbs.values():
        a, b, c = (pose.positions[:, k] for k in limb.joints)
        for u in (b - a, c - b):
            dirs.append(u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12))
    d = np.stack(dirs, axis=1)  # (F, bones, 3)
    jump = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=2), -1, 1)))
    jump = np.radians(np.max(jump, axis=1))  # (F-1,)
    med = float(np.median(jump))
    skipped = []
    for k in range(min(3, clip.n_frames - 3)):
        if jump[k] > max(10 * med, 0.1):
            skipped = list(range(k + 1))
    return tuple(skipped)


def _bone_paths(pose: Pose, body: BodyFrame, limb: Limb, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bone vectors in body axes, shape ``(2, F, 3)``, divided by their mean lengths, and those lengths."""
    rot = body.matrices()[frames]  # (F, 3, 3) world -> body
    a, b, c = (pose.positions[frames, k] for k in limb.joints)
    vecs = []
    lengths = []
    for u in (b - a, c - b):
        ub = np.einsum("fij,fj->fi", rot, u)
        length = float(np.mean(np.linalg.norm(ub, axis=1)))
        if length < 1e-9:
            raise AnalysisError(f"bone of {limb.name} starting at {limb.joint_names[0]} has zero length")
        vecs.append(ub / length)
        lengths.append(length)
    return np.stack(vecs), np.array(lengths)


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane ``n . x + d = 0`` of points ``(N, 3)``; ``|n| = 1``."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    n = vt[-1]
    return n, float(-n @ centre)


def planarity_score(paths: np.ndarray, frame_time: float, eps: float = MP_EPSILON) -> tuple[float, float, float]:
    """The planarity score of one chain (paper section 4), made scale-free.

    ``paths`` are the chain's bone-end paths relative to each bone's start
    joint, in body axes, divided by the bone's length (so in bone lengths),
    shape ``(bones, frames, 3)``, sampled every ``frame_time`` seconds. With
    ``n . x + d = 0`` their common least-squares plane:

    * ``E = sum over bones of the mean over frames of |n . x + d|``: the
      paper sums *signed* distances, which vanish for a least-squares plane;
      we take absolute ones, and the mean rather than the sum over frames;
    * ``m = sum over bones of the path length per second``
      (``sum |x(t+1) - x(t)| / duration``): the paper sums the path length
      over the clip, which grows with the clip's duration;
    * ``Mp = m / (E + eps)`` with the paper's ``eps = 0.01``.

    Both terms are in bone lengths, so ``Mp`` does not depend on the units,
    the skeleton's size, the frame rate or the clip's length. Its scale is
    not the paper's: on the shipped CMU clips, walks score about 35-45, the
    run and the jumping jacks 20-30 and the dance 10-13.

    Returns:
        ``(Mp, E, m)``.
    """
    pts = paths.reshape(-1, 3)
    n, d = fit_plane(pts)
    e = float(np.sum(np.mean(np.abs(paths @ n + d), axis=1)))
    duration = max(paths.shape[1] - 1, 1) * frame_time
    m = float(np.sum(np.linalg.norm(np.diff(paths, axis=1), axis=2))) / duration
    return m / (e + eps), e, m


def joint_plane(paths: np.ndarray) -> np.ndarray:
    """Unit normal of the least-squares plane *through the joints* of bone paths ``(..., 3)``.

    A link turns about its joint, so its plane passes through the joint: the
    normal is the direction along which the (uncentred) bone vectors spread
    least.
    """
    pts = paths.reshape(-1, 3)
    w, v = np.linalg.eigh(pts.T @ pts)
    return v[:, 0]


def snap_plane(paths: np.ndarray) -> tuple[PlaneName, float, np.ndarray]:
    """The anatomical plane that keeps most of a chain's motion.

    The chosen plane (through the joints) has the least squared out-of-plane
    component of the body-frame bone paths ``(bones, frames, 3)``. A plane
    fitted with a free offset is ill-posed for short arcs (a 30-degree swing
    is nearly a straight line), so it is not used for snapping.

    Returns:
        ``(plane, angle in degrees between the plane and the best plane through
        the joints, that best plane's normal)``.
    """
    pts = paths.reshape(-1, 3)
    cost = {p: float(np.sum((pts @ _PLANE_BASIS[p][0]) ** 2)) for p in PLANE_NAMES}
    best = min(PLANE_NAMES, key=cost.__getitem__)
    normal = joint_plane(pts)
    return best, _angle_to(best, normal), normal


def _angle_to(plane: PlaneName, normal: np.ndarray) -> float:
    cos = abs(float(_PLANE_BASIS[plane][0] @ normal))
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))))


def plane_angles(vecs: np.ndarray, plane: PlaneName) -> np.ndarray:
    """Absolute in-plane angle of body-frame vectors ``(..., 3)``, radians, unwrapped on the last-but-one axis."""
    _, e1, e2 = _PLANE_BASIS[plane]
    return np.unwrap(np.arctan2(vecs @ e2, vecs @ e1), axis=-1)


def _relative_angles(paths: np.ndarray, plane: PlaneName) -> np.ndarray:
    """Bone angles relative to their parents, shape ``(2, F)``."""
    absolute = plane_angles(paths, plane)  # (2, F)
    rel = absolute.copy()
    rel[1] = np.unwrap(absolute[1] - absolute[0])
    return rel


def _snapped_angles(pose: Pose, body: BodyFrame, limbs: Mapping[str, Limb], frames: np.ndarray) -> np.ndarray:
    """Every chain's bone angles in its snapped plane over ``frames``, stacked: ``(2 * chains, F)``."""
    chans = []
    for c in CHAIN_NAMES:
        paths = _bone_paths(pose, body, limbs[c], frames)[0]
        chans.append(_relative_angles(paths, snap_plane(paths)[0]))
    return np.concatenate(chans)


def lagged_correlation(z: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Correlation of standardised channels with themselves ``L`` frames later, for each lag ``L``.

    ``r(L) = mean_{c,t} z[c,t] z[c,t+L] / mean_c sqrt(mean_t z[c,t]^2 * mean_t z[c,t+L]^2)`` over the
    overlap ``t < n - L``. The sums of products come from one FFT (Wiener-Khinchin) and the energies
    from prefix sums, so this is O(C n log n) in frames rather than O(C n^2) lag by lag; it agrees with
    the direct sums to rounding (tested).
    """
    c, n = z.shape
    size = 1 << int(np.ceil(np.log2(max(2 * n - 1, 1))))  # zero-padded: no circular wrap-around
    spec = np.fft.rfft(z, size, axis=1)
    prod = np.fft.irfft(np.sum(spec.real**2 + spec.imag**2, axis=0), size)[:n]
    energy = np.concatenate([np.zeros((c, 1)), np.cumsum(z * z, axis=1)], axis=1)  # energy[:, k] = sum_{t<k}
    overlap = (n - lags).astype(float)
    head = energy[:, n - lags] / overlap  # mean of z[:, :n-L]^2
    tail = (energy[:, [n]] - energy[:, lags]) / overlap  # mean of z[:, L:]^2
    den = np.mean(np.sqrt(np.maximum(head * tail, 0.0)), axis=0)
    return (prod[lags] / (c * overlap)) / den


def active_span(x: np.ndarray, frame_time: float, level: float = 0.15) -> tuple[int, int]:
    """Frames ``[lo, hi)`` from the first to the last moment the limbs move.

    Activity is the RMS over channels of the angular speed, smoothed over a quarter second; a frame is
    active above ``level`` times the clip's 90th percentile of it. A clip that moves throughout keeps
    every frame; a still start or end (standing before a walk, an idle second) is cut off.
    """
    n = x.shape[1]
    if n < 8:
        return 0, n
    speed = np.sqrt(np.mean(np.gradient(x, axis=1) ** 2, axis=0))
    k = max(1, int(round(0.25 / frame_time)))
    smooth = np.convolve(speed, np.ones(k) / k, mode="same")
    ref = float(np.percentile(smooth, 90))
    if ref <= 0:
        return 0, n
    active = np.flatnonzero(smooth > level * ref)
    if active.size == 0:
        return 0, n
    pad = k // 2
    return max(0, int(active[0]) - pad), min(n, int(active[-1]) + 1 + pad)


def _window_motion(x: np.ndarray, period: int) -> np.ndarray:
    """RMS over channels of each ``period``-frame window's standard deviation, for every window start."""
    c = np.concatenate([np.zeros((x.shape[0], 1)), np.cumsum(x, axis=1)], axis=1)
    c2 = np.concatenate([np.zeros((x.shape[0], 1)), np.cumsum(x * x, axis=1)], axis=1)
    s1 = (c[:, period:] - c[:, :-period]) / period
    s2 = (c2[:, period:] - c2[:, :-period]) / period
    return np.sqrt(np.mean(np.maximum(s2 - s1 * s1, 0.0), axis=0))


def find_cycle(angles: np.ndarray, frame_time: float, first_frame: int, min_period_s: float = 0.3) -> Cycle | None:
    """Period by autocorrelation and the window that best closes on itself.

    Args:
        angles: Bone angles, shape ``(channels, frames)``, radians.
        frame_time: Seconds per frame.
        first_frame: File frame number of ``angles[:, 0]``.
        min_period_s: Shortest period considered.

    Returns:
        The cycle, or ``None`` when the clip shows no repeat.

    Raises:
        CycleError: The clip is too short to hold two periods of
            ``min_period_s`` (the caller adds file and line).
    """
    span = np.ptp(angles, axis=1)
    use = span > np.radians(5.0)
    if not use.any():
        use = span > 0
    if not use.any():
        use = np.ones(angles.shape[0], dtype=bool)
    # Only the stretch where the limbs move: a clip that stands still first (or last) would otherwise
    # dilute the correlation and offer its still frames as a perfectly closing "cycle".
    lo, hi = active_span(angles[use], frame_time)
    first_frame += lo
    x = angles[use][:, lo:hi]
    n = x.shape[1]
    z = (x - x.mean(axis=1, keepdims=True)) / np.maximum(x.std(axis=1, keepdims=True), 1e-12)
    lmin = max(3, int(np.ceil(min_period_s / frame_time)))
    # Need some overlap left at the longest lag to trust the correlation.
    lmax = n - max(lmin // 2, int(0.15 * n), 3)
    if lmax <= lmin + 1:
        raise CycleError(f"{n} motion frames ({n * frame_time:.2f} s) are too short to find one motion cycle")
    lags = np.arange(lmin, lmax + 1)
    r = lagged_correlation(z, lags)
    inner = r[1:-1]
    peaks = np.flatnonzero((inner >= r[:-2]) & (inner >= r[2:]) & (inner > 0.3)) + 1
    if peaks.size == 0:
        return None
    best = float(r[peaks].max())
    i = int(peaks[np.argmax(r[peaks] >= 0.85 * best)])
    period = int(lags[i])
    # Window start that best closes: compare poses (and their neighbours) a period apart, among the windows
    # that move at least half as much as the liveliest one (a walk's fade-in closes well too, on less motion).
    diff = x[:, period:] - x[:, :-period]  # (C, n - period)
    cost = np.sqrt(np.mean(diff**2, axis=0))
    if cost.size >= 5:
        cost = np.convolve(cost, np.ones(3) / 3, mode="same")
    motion = _window_motion(x, period)[: cost.size]
    cost = np.where(motion >= 0.5 * motion.max(), cost, np.inf)
    s = int(np.argmin(cost))
    closure = float(np.degrees(np.sqrt(np.mean((x[:, s + period] - x[:, s]) ** 2))))
    return Cycle(
        first_frame + s, first_frame + s + period, period, period * frame_time, closure, float(r[i]), "auto",
        (first_frame, first_frame + n),
    )


def _dominant(angles: np.ndarray, period_s: float) -> tuple[int, float]:
    """Dominant harmonic (>= 1) of one cycle of a bone angle."""
    cyc = angles[:-1] - np.mean(angles[:-1])
    if cyc.size < 4:
        return 1, 1.0 / period_s
    spec = np.abs(np.fft.rfft(cyc))
    k = int(np.argmax(spec[1:]) + 1)
    return k, k / period_s


def analyze(clip: Clip, options: AnalysisOptions | None = None, pose: Pose | None = None) -> MotionAnalysis:
    """Analyse a clip: limbs, body frame, cycle, planes, bone angles, Mp.

    Args:
        clip: The clip.
        options: Settings; defaults find everything automatically.
        pose: Its forward kinematics, if already computed.

    Returns:
        The analysis.

    Raises:
        LimbNotFoundError: Limbs cannot be found.
        CycleError: The clip is too short or not periodic enough for a cycle,
            or the given frames are out of range.
    """
    opt = options or AnalysisOptions()
    if pose is None:
        pose = forward_kinematics(clip)
    limbs = find_limbs(clip, pose, dict(opt.limbs) if opt.limbs else None, opt.source)
    body = body_frame(clip, pose, limbs)
    warnings: list[str] = []
    skipped = reference_frames(clip, pose, limbs) if opt.skip_reference else ()
    first = len(skipped)

    if opt.frames is not None:
        start, end = opt.frames
        problem = None
        if end >= clip.n_frames:
            problem = f"end {end} is beyond the clip's last frame {clip.n_frames - 1}"
        elif start < 0 or end <= start:
            problem = f"frames [{start}, {end}] must satisfy 0 <= start < end"
        elif end - start < 8:
            problem = f"a cycle of {end - start} frames is too short (8 at least)"
        if problem:
            raise CycleError(problem, file=opt.source, field="motion.frames")
        seg = np.arange(start, end + 1)
        ang = _snapped_angles(pose, body, limbs, seg)
        closure = float(np.degrees(np.sqrt(np.mean((ang[:, -1] - ang[:, 0]) ** 2))))
        cycle = Cycle(start, end, end - start, (end - start) * clip.frame_time, closure, float("nan"), "design")
    else:
        frames = np.arange(first, clip.n_frames)
        if frames.size < 8:
            raise CycleError(
                f"clip has {frames.size} motion frames, too short for one cycle",
                file=clip.path,
                line=clip.frames_line,
            )
        ang = _snapped_angles(pose, body, limbs, frames)
        try:
            found = find_cycle(ang, clip.frame_time, first)
        except CycleError as exc:
            raise CycleError(exc.message, file=clip.path, line=clip.frames_line) from None
        if found is None:
            # Not periodic: analyse the whole clip so the user still sees planes and Mp.
            end = clip.n_frames - 1
            closure = float(np.degrees(np.sqrt(np.mean((ang[:, -1] - ang[:, 0]) ** 2))))
            found = Cycle(first, end, end - first, (end - first) * clip.frame_time, closure, float("nan"), "whole")
            warnings.append(
                "no repeating motion cycle found: the whole clip is analysed as one; "
                "give motion.frames in design.json to choose a cycle"
            )
        cycle = found
        if cycle.searched is not None and cycle.searched != (first, clip.n_frames):
            a, b = cycle.searched
            still = [f"{first}-{a - 1}"] * (a > first) + [f"{b}-{clip.n_frames - 1}"] * (b < clip.n_frames)
            warnings.append(f"frames {' and '.join(still)} are still (no limb moves): the cycle was searched in "
                            f"frames {a}-{b - 1}")
        if cycle.closure_deg > 10:
            warnings.append(f"cycle closes with {cycle.closure_deg:.1f} deg RMS error; the motion is not very periodic")

    seg = np.arange(cycle.start, cycle.end + 1)
    rot = body.matrices()[seg]
    hips = 0.5 * (pose.positions[seg, limbs["left_leg"].joints[0]] + pose.positions[seg, limbs["right_leg"].joints[0]])
    chains = []
    for cname in CHAIN_NAMES:
        limb = limbs[cname]
        paths, lengths = _bone_paths(pose, body, limb, seg)
        mp, _, _ = planarity_score(paths, clip.frame_time)
        plane, snap_deg, normal = snap_plane(paths[:, :-1])
        plane_source: Literal["snapped", "design"] = "snapped"
        if opt.planes and cname in opt.planes:
            plane, plane_source = opt.planes[cname], "design"
            snap_deg = _angle_to(plane, normal)
        n_ls, d_ls = fit_plane(paths[:, :-1].reshape(-1, 3))
        residual = float(np.sqrt(np.mean((paths[:, :-1] @ n_ls + d_ls) ** 2)))
        out_of_plane = float(np.sqrt(np.mean((paths[:, :-1] @ _PLANE_BASIS[plane][0]) ** 2)))
        rel = _relative_angles(paths, plane)
        still = all(float(np.ptp(rel[k])) < opt.fixed_threshold_rad for k in range(2))
        if still and plane != "sagittal" and plane_source == "snapped":
            # No bone of the limb moves: its plane says nothing of a motion, and a still limb is laid in the
            # sagittal plane, where the frame's tie rods carry its plates like the others'.
            warnings.append(f"{cname}: no bone moves; laid in the sagittal plane, not its {plane} one")
            plane = "sagittal"
            snap_deg = _angle_to(plane, normal)
            out_of_plane = float(np.sqrt(np.mean((paths[:, :-1] @ _PLANE_BASIS[plane][0]) ** 2)))
            rel = _relative_angles(paths, plane)
        bones = []
        for k in range(2):
            rng = float(np.ptp(rel[k]))
            harm, freq = _dominant(rel[k], cycle.period_s)
            bones.append(
                BoneAngles(
                    limb.bone_names[k], limb.joint_names[k], float(lengths[k]), rel[k], rng,
                    rng < opt.fixed_threshold_rad or still, harm, freq,
                )
            )
        root = np.mean(np.einsum("fij,fj->fi", rot, pose.positions[seg, limb.joints[0]] - hips), axis=0)
        chains.append(
            ChainAnalysis(cname, limb.joint_names, limb.source, plane, plane_source, normal, snap_deg,
                          residual, out_of_plane, mp, (bones[0], bones[1]), root)
        )
        if snap_deg > 30:
            warnings.append(f"{cname}: its best plane is {snap_deg:.0f} deg from the {plane} plane")

    moving = [c for c in chains if not all(b.fixed for b in c.bones)]
    if not moving:
        status = AnalysisStatus.NO_MOTION
        mp = float("nan")
        warnings.append("no bone moves more than the fixed threshold")
    else:
        mp = float(min(c.mp for c in moving))
        status = AnalysisStatus.OK if mp >= LOW_MP else AnalysisStatus.LOW_PLANARITY
        if cycle.source == "whole":
            status = AnalysisStatus.NOT_PERIODIC
    return MotionAnalysis(status, clip.path, clip.n_frames, clip.frame_time, tuple(skipped), cycle, mp,
                          tuple(chains), body, tuple(warnings))
