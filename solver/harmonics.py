"""Per-joint harmonic analysis: how much of each bone's angle a single four-bar cannot replay.

A crank-rocker four-bar turned at ``m`` whole turns per cycle makes an output with period ``1/m`` cycle, so
its spectrum holds only harmonics ``m, 2m, 3m ...``, and in practice it is close to one sinusoid with a
little quick return. A knee that flexes twice per stride has much of its variance in harmonic 2 beside a
strong harmonic 1: no whole speed reaches both. This module measures, before any solve:

- the share of each bone angle's variance (about its mean) in harmonics 1, 2, 3 and 4 or more;
- the RMS a pure sinusoid leaves (the best single harmonic, at any whole number of oscillations per cycle);
- the RMS the best single four-bar leaves when it is driven at a uniform whole speed (1 or 2 turns per
  cycle, either sense) relative to the bone's parent. In the chain a child module's input also carries its
  parent's swing (the paper's eq. 2), so this is the idealised floor of one four-bar per joint, not the
  chain's result: ``cadgen solve`` gives that.

A joint whose floor is above ``need_more_deg`` is flagged: one four-bar cannot replay it that well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from solver.analysis import MotionAnalysis
from solver.motion import FitSettings, _fit_module, _simulate_one

DEFAULT_NEED_MORE_DEG = 6.0  # issue 14's worst-bone goal: above it a joint needs more than one four-bar
SPEEDS = (1, -1, 2, -2)


class HarmonicStatus(str, Enum):
    """Outcome of the harmonic analysis."""

    OK = "ok"  # every moving joint is within reach of one four-bar
    NEEDS_MORE = "needs_more"  # some joint's floor is above the threshold
    ALL_FIXED = "all_fixed"  # nothing moves


@dataclass(frozen=True)
class JointHarmonics:
    """One bone's spectrum over the cycle and what one four-bar can reach.

    Attributes:
        limb: Limb name.
        bone: Bone name.
        joint: Joint it turns about.
        fixed: True for a fixed bone (no module; the figures below are then of its small residual motion).
        rms_deg: RMS of the angle about its mean, degrees.
        shares: Share of that variance in harmonics 1, 2, 3 and >= 4 (they sum to 1; all 0 when still).
        sinusoid_rms_deg: RMS left by the best single harmonic (any whole number per cycle).
        fourbar_rms_deg: RMS left by the best single four-bar at a uniform whole speed (None when fixed).
        fourbar_turns: Its signed turns per cycle (None when fixed).
        needs_more: True when ``fourbar_rms_deg`` is above the threshold.
    """

    limb: str
    bone: str
    joint: str
    fixed: bool
    rms_deg: float
    shares: tuple[float, float, float, float]
    sinusoid_rms_deg: float
    fourbar_rms_deg: float | None
    fourbar_turns: int | None
    needs_more: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, every number finite."""
        return {"limb": self.limb, "bone": self.bone, "joint": self.joint, "fixed": self.fixed,
                "rms_deg": self.rms_deg, "harmonic_shares": {"1": self.shares[0], "2": self.shares[1],
                                                             "3": self.shares[2], "4+": self.shares[3]},
                "sinusoid_rms_deg": self.sinusoid_rms_deg, "fourbar_rms_deg": self.fourbar_rms_deg,
                "fourbar_turns": self.fourbar_turns, "needs_more": self.needs_more}


@dataclass(frozen=True)
class HarmonicAnalysis:
    """Every joint's harmonics.

    Attributes:
        status: See :class:`HarmonicStatus`.
        joints: One per bone, in the analysis' limb order, root bone first.
        need_more_deg: The threshold used for ``needs_more``.
    """

    status: HarmonicStatus
    joints: tuple[JointHarmonics, ...]
    need_more_deg: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"status": self.status.value, "need_more_deg": self.need_more_deg,
                "joints": [j.to_dict() for j in self.joints]}


def _power(angles: np.ndarray) -> np.ndarray:
    """Share of the variance of one cycle (``angles[:-1]``; the last sample closes it) in each harmonic
    1, 2, ... (empty when the angle is still)."""
    y = np.unwrap(np.asarray(angles, dtype=float))[:-1]
    power = np.abs(np.fft.rfft(y - y.mean()))[1:] ** 2
    if y.size % 2 == 0 and power.size:
        power[-1] /= 2.0  # the Nyquist bin is counted once in the variance, the others twice
    total = float(power.sum())
    return power / total if total > 0.0 and math.isfinite(total) else np.zeros(0)


def spectrum_shares(angles: np.ndarray) -> tuple[float, float, float, float]:
    """Shares of the variance of one cycle in harmonics 1, 2, 3 and >= 4 (all 0 when still)."""
    return _shares(_power(angles))


def _shares(p: np.ndarray) -> tuple[float, float, float, float]:
    """:func:`spectrum_shares` from the per-harmonic shares :func:`_power` gives."""
    if not p.size:
        return (0.0, 0.0, 0.0, 0.0)
    head = [float(p[k]) if k < p.size else 0.0 for k in range(3)]
    return (head[0], head[1], head[2], max(0.0, 1.0 - sum(head)))


def best_fourbar(angles: np.ndarray, settings: FitSettings | None = None,
                 speeds: tuple[int, ...] = SPEEDS) -> tuple[float, int]:
    """RMS (degrees) and signed turns of the best single four-bar module replaying ``angles`` (one cycle,
    relative to the parent) with its crank at a uniform whole speed."""
    # Twice the solve's starts: "at best" should not hang on one unlucky start (6 missed a four-bar's own
    # motion by 1.5 deg in a test; 8 and more find it to 0.3 deg).
    s = settings or FitSettings(starts=12)
    y = np.unwrap(np.asarray(angles, dtype=float))
    n = y.size - 1
    t = np.arange(n + 1) / n
    zero = np.zeros_like(t)
    best = (math.inf, speeds[0])
    # An output of period 1/|m| cycle holds only harmonics |m|, 2|m| ...: the variance in the others is a floor
    # no such four-bar goes below, so a speed whose floor is above the best so far is not fitted.
    power = _power(y)
    sd = float(np.degrees(np.std(y[:-1])))
    for m in speeds:
        if power.size:
            off = sum(float(power[k - 1]) for k in range(1, power.size + 1) if k % abs(m))
            if sd * math.sqrt(max(0.0, off)) >= best[0]:
                continue
        mod, _, _, _ = _fit_module(y, t, zero, m, s)
        model = _simulate_one(mod, t, zero)
        err = np.angle(np.exp(1j * (y - model)))[:-1]
        rms = float(np.degrees(np.sqrt(np.mean(err ** 2))))
        if rms < best[0]:
            best = (rms, m)
    return best


def harmonic_analysis(analysis: MotionAnalysis, need_more_deg: float = DEFAULT_NEED_MORE_DEG,
                      settings: FitSettings | None = None) -> HarmonicAnalysis:
    """Spectrum and one-four-bar floor of every bone of ``analysis``."""
    joints = []
    for chain in analysis.chains:
        for b in chain.bones:
            y = np.unwrap(np.asarray(b.angles, dtype=float))
            cyc = y[:-1]
            rms = float(np.degrees(np.std(cyc))) if cyc.size else 0.0
            p = _power(y)
            shares = _shares(p)
            sinus = rms * math.sqrt(max(0.0, 1.0 - float(p.max()))) if p.size else 0.0
            if b.fixed or cyc.size < 4:
                joints.append(JointHarmonics(chain.name, b.name, b.joint, True, rms, shares, sinus, None, None,
                                             False))
                continue
            fb, turns = best_fourbar(y, settings)
            joints.append(JointHarmonics(chain.name, b.name, b.joint, False, rms, shares, sinus, fb, turns,
                                         fb > need_more_deg))
    moving = [j for j in joints if not j.fixed]
    status = (HarmonicStatus.ALL_FIXED if not moving else
              HarmonicStatus.NEEDS_MORE if any(j.needs_more for j in moving) else HarmonicStatus.OK)
    return HarmonicAnalysis(status, tuple(joints), float(need_more_deg))
