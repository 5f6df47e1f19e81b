"""Motion approximation: a chain of oscillation modules per limb (paper section 3.2).

Each moving bone ``i`` of a limb is driven by module ``M_i``: a crank-rocker
four-bar (:mod:`solver.fourbar`) whose input crank turns ``m_i`` whole times
per motion cycle relative to the parent link, so the automaton never drifts.
With ``t`` the cycle phase in ``[0, 1)`` (one hand-crank turn per cycle):

    theta_i(t) = theta_i0 + 2 pi m_i t + (phi_{i-1}(t) - phi_{i-1}(0))   (eq. 2)
    link_i(t)  = phi_i(theta_i(t)) + beta_i

The last term of eq. 2 is there because gear ``A_i`` rolls around ``D_i``
when the parent link turns (DESIGN.md section 2); the root module's parent is
the fixed body. ``beta_i`` is the angle at which link ``l_i`` is fixed to
its output crank, a free design choice, so the fit matches the bone angle up
to a constant as the paper's eq. 3 does with differences.

Fitting, as the paper's two steps:

1. Per module, from the root outward: the dominant Fourier component of the
   bone angle (eq. 4) gives three (theta, phi) precision pairs, Freudenstein
   synthesis gives starting bar ratios (several starts, the crank-rocker ones
   kept), and SLSQP minimises eq. 3 (``sum sin^2(error / 2)``) plus a small
   bar-ratio term under the Grashof crank-rocker, arccos-domain and
   transmission-angle constraints.
2. The module speeds are freed (continuous) over the cycle repeated 10 times,
   then made whole by the paper's floor/ceil branch and bound from the root
   outward, re-optimising at each branch.

Everything is deterministic: the starts are a fixed grid, SLSQP has no
randomness; ``seed`` only orders ties.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from scipy.optimize import minimize

from solver.analysis import ChainAnalysis, MotionAnalysis
from cadgen_base.errors import AnalysisError, InputError
from solver.fourbar import (
    FourBar,
    assembly_margins,
    freudenstein,
    grashof_margins,
    output_angle,
    output_partials,
    transmission_angle,
    transmission_extremes,
)

TWO_PI = 2 * np.pi
_THETA_SAMPLES = np.linspace(0, TWO_PI, 73)[:-1]


@dataclass(frozen=True)
class FitSettings:
    """Settings of the motion fit.

    Attributes:
        bar_ratio_weight: Weight of ``sum ln(x / g)^2`` over the bars, against
            the mean of ``sin^2(error / 2)`` (3e-5 makes a unit of log-ratio squared
            cost what 0.63 deg RMS error does; 1e-4, the first default, 1.15 deg,
            left the run's arms 0.2 deg worse, for figures 1-7 % smaller (median):
            ``benchmarks/bench_bar_weight.py``).
        min_transmission_deg: Smallest transmission angle allowed (a linkage
            near 0 or 180 degrees jams).
        grashof_margin: Margin on the crank-rocker inequalities, in ground
            lengths.
        max_turns: Largest whole number of crank turns per cycle for a module.
        repeat_cycles: Cycles repeated when the speeds are continuous (paper: 10).
        starts: Freudenstein starts tried per module.
        max_iter: SLSQP iteration limit per run.
        seed: Orders equal-cost starts; the fit is deterministic.
        cams: ``auto`` (the default: a joint whose four-bar leaves much error gets a cam module where the degrees
            it saves are worth its parts, :func:`solver.mechanism.build.choose_cams`) or ``off`` (every moving
            bone a four-bar).
        parts_per_degree: What a degree of RMS error is worth in parts added (the cam's choice).
        codesign: ``auto`` (the default: the joint motion and layout optimisation,
            :mod:`solver.mechanism.codesign`, iterates the layout and the cam modules while its objective falls)
            or ``off`` (the fit, then the layout, once).
        motion_weight: What one degree of one bone's RMS error as built is worth in the layout's energy, in the
            joint optimisation's objective.
    """

    bar_ratio_weight: float = 3e-5
    min_transmission_deg: float = 20.0
    grashof_margin: float = 0.02
    max_turns: int = 3
    repeat_cycles: int = 10
    starts: int = 6
    max_iter: int = 200
    seed: int = 0
    cams: str = "auto"
    parts_per_degree: float = 2.0
    codesign: str = "auto"
    motion_weight: float = 5.0


class FitStatus(str, Enum):
    """Outcome of a limb's fit."""

    OK = "ok"
    """Every moving bone has a module; the optimiser converged."""
    ALL_FIXED = "all_fixed"
    """No bone of the limb moves more than the threshold: no modules."""
    NOT_CONVERGED = "not_converged"
    """The optimiser stopped without a feasible optimum; see the message."""


@dataclass(frozen=True)
class ModuleFit:
    """The fitted parameters of one oscillation module.

    Attributes:
        b: Input crank, in ground lengths.
        c: Output crank, in ground lengths.
        g: Ground (1: the scale is free until the layout).
        h: Coupler, in ground lengths.
        branch: Assembly mode of the four-bar, +1 or -1.
        theta0: Input crank angle at ``t = 0``, radians (from the ground line).
        phi0: Output crank angle at ``t = 0``, radians (from the ground line).
        beta: Link angle minus output crank angle, radians.
        turns: ``m_i``, input-crank turns per cycle relative to the parent link,
            signed: the sense of rotation (the same for every module of a limb,
            as the belts keep it; it matters because eq. 2 adds the parent's
            rotation).
        speed_ratio: ``m_i / m_{i-1}`` (the pulley ratio P/R feeding this
            module) for a chained module, ``m_1`` (turns per hand-crank turn)
            for the root.
        min_transmission_deg: Smallest transmission angle over a turn.
        turns_continuous: The speed (turns per cycle) of step 2, before it
            was made whole.
    """

    b: float
    c: float
    g: float
    h: float
    branch: int
    theta0: float
    phi0: float
    beta: float
    turns: int
    speed_ratio: float
    min_transmission_deg: float
    turns_continuous: float

    @property
    def fourbar(self) -> FourBar:
        """The linkage."""
        return FourBar(self.b, self.c, self.g, self.h, self.branch)


@dataclass(frozen=True, eq=False)
class BoneFit:
    """How well one bone is replayed.

    Attributes:
        name: Bone name (``thigh``...).
        joint: Joint it turns about.
        range_deg: Mocap range over the cycle.
        fixed: True when the bone is fixed (no module).
        rms_deg: RMS error between mocap and mechanism angle over one cycle
            (both relative to the parent), with whole-number speeds.
        max_deg: Largest error.
        rms_continuous_deg: RMS error with continuous speeds (step 2 before
            the speeds are made whole), over the cycle repeated
            ``repeat_cycles`` times, so drift counts.
        module: The module driving it, ``None`` when fixed.
        target: Mocap angles, radians, one per cycle sample.
        fitted: Mechanism angles at the same samples.
    """

    name: str
    joint: str
    range_deg: float
    fixed: bool
    rms_deg: float
    max_deg: float
    rms_continuous_deg: float
    module: ModuleFit | None
    target: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class ChainFit:
    """The fit of one limb.

    Attributes:
        name: Chain name.
        plane: Its plane.
        status: See :class:`FitStatus`.
        bones: One per bone, root first.
        time_s: Seconds spent fitting this limb.
        message: What the optimiser said when it did not converge, else ``""``.
    """

    name: str
    plane: str
    status: FitStatus
    bones: tuple[BoneFit, ...]
    time_s: float
    message: str = ""


@dataclass(frozen=True, eq=False)
class MotionFit:
    """The motion fit of the whole figure.

    Attributes:
        chains: One per limb, in analysis order.
        period_s: Duration of one cycle (one hand-crank turn).
        samples: Samples per cycle used for the fit.
    """

    chains: tuple[ChainFit, ...]
    period_s: float
    samples: int

    def chain(self, name: str) -> ChainFit:
        """The chain called ``name``."""
        for c in self.chains:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def ok(self) -> bool:
        """True when no limb failed to converge."""
        return all(c.status is not FitStatus.NOT_CONVERGED for c in self.chains)


# --- the model ---------------------------------------------------------------------------------

@dataclass
class _Module:
    """Mutable per-module state during the fit: x = (b, c, h, theta0, beta), g = 1."""

    x: np.ndarray
    branch: int
    speed: float


def _simulate(mods: list[_Module], t: np.ndarray) -> list[np.ndarray]:
    """Link angles (relative to parents) of a chain of modules at phases ``t``."""
    parent = np.zeros_like(t)
    out = []
    for m in mods:
        b, c, h, th0, beta = m.x
        theta = th0 + TWO_PI * m.speed * t + parent
        phi = output_angle(theta, b, c, 1.0, h, m.branch)
        out.append(phi + beta)
        parent = phi - output_angle(th0, b, c, 1.0, h, m.branch)  # the parent's turn since t = 0
    return out


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % TWO_PI - np.pi


def _cost_terms(target: np.ndarray, model: np.ndarray) -> float:
    return float(np.mean(np.sin(0.5 * (target - model)) ** 2))


def _bar_term(x: np.ndarray) -> float:
    return float(np.log(x[0]) ** 2 + np.log(x[1]) ** 2 + np.log(x[2]) ** 2)


def _chain_cost(z: np.ndarray, branches: list[int], speeds: list[float | None], targets: list[np.ndarray],
                t: np.ndarray, weight: float, parent: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """The fit's cost of a chain of modules and its exact gradient in ``z`` (SLSQP's ``jac=True``).

    ``z`` holds (b, c, h, theta0, beta) per module, then the speeds marked None in ``speeds`` (free). The cost
    is the one of :func:`_simulate` with :func:`_cost_terms` and :func:`_bar_term`; the gradient follows each
    module's input angle through its parents (forward mode, one row per variable). ``parent``: the first
    module's parent turn, fixed (step 1 fits one module on a parent already fitted).
    """
    nv, n = z.size, len(branches)
    turn = np.zeros_like(t) if parent is None else parent
    d_turn = np.zeros((nv, t.size))
    cost, grad = 0.0, np.zeros(nv)
    free = iter(range(5 * n, nv))
    for i, (branch, target) in enumerate(zip(branches, targets)):
        b, c, h, th0, beta = z[5 * i:5 * i + 5]
        if speeds[i] is None:
            j = next(free)
            speed = z[j]
        else:
            j, speed = -1, speeds[i]
        theta = th0 + TWO_PI * speed * t + turn
        d_theta = d_turn.copy()
        d_theta[5 * i + 3] += 1.0
        if j >= 0:
            d_theta[j] += TWO_PI * t
        phi, p_t, p_b, p_c, p_h = output_partials(theta, b, c, h, branch)
        d_phi = p_t * d_theta
        d_phi[5 * i] += p_b
        d_phi[5 * i + 1] += p_c
        d_phi[5 * i + 2] += p_h
        err = target - (phi + beta)
        cost += float(np.mean(np.sin(0.5 * err) ** 2))
        # d/dz mean(sin^2(err / 2)) = -mean(sin(err) / 2 * d model / dz); d model / d beta = 1.
        s_err = -0.5 * np.sin(err)
        grad += d_phi @ s_err / t.size
        grad[5 * i + 4] += float(np.mean(s_err))
        # The next module's parent turn: this one's output since t = 0, phi(theta) - phi(theta0).
        phi0, q_t, q_b, q_c, q_h = output_partials(th0, b, c, h, branch)
        turn = phi - phi0
        d_turn = d_phi
        d_turn[5 * i:5 * i + 4] -= np.array([q_b, q_c, q_h, q_t]).reshape(4, 1)
        bars = z[5 * i:5 * i + 3]
        cost += weight * float(np.sum(np.log(bars) ** 2))
        grad[5 * i:5 * i + 3] += weight * 2 * np.log(bars) / bars
    return cost, grad


# --- step 1: one module at a time ---------------------------------------------------------------

def _dominant_component(y: np.ndarray) -> tuple[int, float, float, float]:
    """Dominant harmonic ``k``, amplitude, phase and mean of a cycle ``y`` (eq. 4)."""
    n = y.size
    spec = np.fft.rfft(y - y.mean())
    k = int(np.argmax(np.abs(spec[1:])) + 1)
    amp = 2 * abs(spec[k]) / n
    phase = float(np.angle(spec[k]))
    return k, amp, phase, float(y.mean())


_GRASHOF_JAC = np.array(  # d(margins)/d(b, c, h) of grashof_margins with g = 1: linear
    [[-1, 1, 0], [-1, 0, 0], [-1, 0, 1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1]], dtype=float
)


def _constraints(settings: FitSettings, n_vars: int, idx: list[int]) -> list[dict]:
    """SLSQP constraints (with exact Jacobians) for the modules whose (b, c, h) start at ``idx``.

    Per module: the six crank-rocker margins (:func:`grashof_margins`), the two
    closed-form assembly margins (the arccos domain at every crank angle,
    :func:`assembly_margins`) and the transmission angle at its two extremes
    (``cos(mu)^2 <= cos(mu_min)^2``). All closed form, so no sampling.
    """
    cm2 = math.cos(math.radians(settings.min_transmission_deg)) ** 2
    gm = settings.grashof_margin

    def fun(z: np.ndarray) -> np.ndarray:
        out = []
        for off in idx:
            b, c, h = z[off], z[off + 1], z[off + 2]
            q = transmission_extremes(b, c, 1.0, h)
            out.append(grashof_margins(b, c, 1.0, h) - gm)
            out.append(assembly_margins(b, c, 1.0, h))
            out.append(cm2 - q**2)
        return np.concatenate(out)

    def jac(z: np.ndarray) -> np.ndarray:
        rows = np.zeros((10 * len(idx), n_vars))
        for k, off in enumerate(idx):
            b, c, h = z[off], z[off + 1], z[off + 2]
            r = 10 * k
            rows[r:r + 6, off:off + 3] = _GRASHOF_JAC
            rows[r + 6, off:off + 3] = [-2 * (1 - b), -2 * (c - h), 2 * (c - h)]
            rows[r + 7, off:off + 3] = [-1, 1, 1]
            q = transmission_extremes(b, c, 1.0, h)
            for j, (delta, ddelta) in enumerate(((1 - b, -1.0), (1 + b, 1.0))):
                dq_db = -delta / (h * c) * ddelta
                dq_dc = (c * c - h * h + delta * delta) / (2 * h * c * c)
                dq_dh = (h * h - c * c + delta * delta) / (2 * h * h * c)
                rows[r + 8 + j, off:off + 3] = -2 * q[j] * np.array([dq_db, dq_dc, dq_dh])
        return rows

    return [{"type": "ineq", "fun": fun, "jac": jac}]


def _bounds(n: int) -> list[tuple[float | None, float | None]]:
    return [(0.05, 1.0), (0.1, 6.0), (0.1, 6.0), (None, None), (None, None)] * n


def _starts(target: np.ndarray, t: np.ndarray, parent: np.ndarray, speed: int, settings: FitSettings,
            ) -> list[tuple[float, np.ndarray, int]]:
    """Freudenstein starts for one module: (cost, x, branch), best first."""
    k, amp, phase, mean = _dominant_component(target[:-1])
    amp = max(amp, math.radians(2.0))
    smooth = mean + amp * np.cos(TWO_PI * k * t + phase)
    # Precision instants: the smoothed target's extremes and a point between.
    t_max = ((-phase / (TWO_PI * k)) % (1.0 / k))
    picks = np.array([t_max, t_max + 0.5 / k, t_max + 0.25 / k]) % 1.0
    found: list[tuple[float, np.ndarray, int]] = []
    for th_off in np.linspace(0, TWO_PI, 8, endpoint=False):
        for mid in np.radians([60.0, 90.0, 120.0]):
            theta = th_off + TWO_PI * speed * picks + np.interp(picks, t, parent)
            phi = mid + (np.interp(picks, t, smooth) - mean)
            fb = freudenstein(theta, phi)
            if fb is None:
                continue
            # Scale the ground to 1 and keep only usable crank-rockers.
            if not fb.is_crank_rocker(0.0) or fb.b < 0.05 or max(fb.c, fb.h) > 6:
                continue
            x = np.array([fb.b, fb.c, fb.h, th_off, mean - mid])
            mod = _Module(x, fb.branch, float(speed))
            model = _simulate_one(mod, t, parent)
            cost = _cost_terms(target, model) + settings.bar_ratio_weight * _bar_term(x)
            found.append((cost, x, fb.branch))
    # A generic fallback start: a mild crank-rocker, both modes.
    for branch in (1, -1):
        for th_off in np.linspace(0, TWO_PI, 4, endpoint=False):
            x = np.array([0.3, 0.8, 1.0, th_off, 0.0])
            mod = _Module(x, branch, float(speed))
            x[4] = float(np.angle(np.mean(np.exp(1j * (target - _simulate_one(mod, t, parent))))))
            cost = _cost_terms(target, _simulate_one(mod, t, parent)) + settings.bar_ratio_weight * _bar_term(x)
            found.append((cost, x.copy(), branch))
    rng = np.random.default_rng(settings.seed)
    tie = rng.permutation(len(found))
    order = sorted(range(len(found)), key=lambda i: (round(found[i][0], 12), tie[i]))
    return [found[i] for i in order]


def _simulate_one(mod: _Module, t: np.ndarray, parent: np.ndarray) -> np.ndarray:
    b, c, h, th0, beta = mod.x
    return output_angle(th0 + TWO_PI * mod.speed * t + parent, b, c, 1.0, h, mod.branch) + beta


def _fit_module(target: np.ndarray, t: np.ndarray, parent: np.ndarray, speed: int, settings: FitSettings,
                ) -> tuple[_Module, float, str, bool]:
    """Step 1 for one module: best of several SLSQP runs from Freudenstein starts."""
    best: tuple[float, _Module, str, bool] | None = None
    for cost0, x0, branch in _starts(target, t, parent, speed, settings)[: settings.starts]:
        def f(z: np.ndarray, branch: int = branch) -> float:
            mod = _Module(z, branch, float(speed))
            return _cost_terms(target, _simulate_one(mod, t, parent)) + settings.bar_ratio_weight * _bar_term(z)

        def f_grad(z: np.ndarray, branch: int = branch) -> tuple[float, np.ndarray]:
            return _chain_cost(z, [branch], [float(speed)], [target], t, settings.bar_ratio_weight, parent)

        res = minimize(f_grad, x0, jac=True, method="SLSQP", bounds=_bounds(1),
                       constraints=_constraints(settings, 5, [0]),
                       options={"maxiter": settings.max_iter, "ftol": 1e-12})
        z = res.x if np.all(np.isfinite(res.x)) else x0
        feasible = _feasible(z, settings, [0])
        cost = f(z) if feasible else math.inf
        if best is None or cost < best[0]:
            best = (cost, _Module(z.copy(), branch, float(speed)), str(res.message), bool(res.success) and feasible)
    assert best is not None
    return best[1], best[0], best[2], best[3]


def _feasible(z: np.ndarray, settings: FitSettings, idx: list[int], tol: float = 1e-6) -> bool:
    return all(np.min(con["fun"](z)) >= -tol for con in _constraints(settings, z.size, idx))


# --- step 2: speeds, then whole turns -----------------------------------------------------------

def _joint_fit(mods: list[_Module], targets: list[np.ndarray], t: np.ndarray, settings: FitSettings,
               free_speeds: list[bool]) -> tuple[list[_Module], float, str, bool]:
    """Optimise all modules of a chain together; speeds marked free are continuous."""
    n = len(mods)
    z0 = np.concatenate([m.x for m in mods] + [np.array([m.speed for m, fr in zip(mods, free_speeds) if fr])])
    branches = [m.branch for m in mods]

    def unpack(z: np.ndarray) -> list[_Module]:
        speeds = iter(z[5 * n:])
        return [_Module(z[5 * i:5 * i + 5], branches[i], next(speeds) if free_speeds[i] else mods[i].speed)
                for i in range(n)]

    def f(z: np.ndarray) -> float:
        out = _simulate(unpack(z), t)
        cost = sum(_cost_terms(tg, o) for tg, o in zip(targets, out))
        return cost + settings.bar_ratio_weight * sum(_bar_term(z[5 * i:5 * i + 3]) for i in range(n))

    speed_bounds = [(0.5, settings.max_turns + 0.49) if m.speed > 0 else (-settings.max_turns - 0.49, -0.5)
                    for m, fr in zip(mods, free_speeds) if fr]
    bounds = _bounds(n) + speed_bounds
    speeds = [None if fr else m.speed for m, fr in zip(mods, free_speeds)]

    def f_grad(z: np.ndarray) -> tuple[float, np.ndarray]:
        return _chain_cost(z, branches, speeds, targets, t, settings.bar_ratio_weight)

    res = minimize(f_grad, z0, jac=True, method="SLSQP", bounds=bounds,
                   constraints=_constraints(settings, z0.size, [5 * i for i in range(n)]),
                   options={"maxiter": settings.max_iter, "ftol": 1e-12})
    z = res.x if np.all(np.isfinite(res.x)) else z0
    feasible = _feasible(z, settings, [5 * i for i in range(n)])
    if not feasible or f(z) > f(z0):
        z, feasible = z0, _feasible(z0, settings, [5 * i for i in range(n)])
    return unpack(z), f(z), str(res.message), feasible


def _repeat(target: np.ndarray, reps: int) -> tuple[np.ndarray, np.ndarray]:
    """Phases and targets of ``reps`` cycles (the closing sample dropped but for the last)."""
    n = target.size - 1
    t = np.arange(n * reps + 1) / n
    y = np.concatenate([np.tile(target[:-1], reps), target[-1:]])
    return t, y


def fit_chain(chain: ChainAnalysis, settings: FitSettings | None = None) -> ChainFit:
    """Fit one limb's modules to its bone angles.

    Args:
        chain: The limb's analysis (bone angles over one cycle).
        settings: Fit settings.

    Returns:
        The limb's fit; its status says whether the optimiser converged.
    """
    s = settings or FitSettings()
    t0 = time.perf_counter()
    moving = [b for b in chain.bones if not b.fixed]
    if not moving:
        bones = tuple(
            BoneFit(b.name, b.joint, b.range_deg, True, _fixed_rms(b.angles), _fixed_max(b.angles),
                    _fixed_rms(b.angles), None, b.angles, np.full_like(b.angles, np.mean(b.angles)))
            for b in chain.bones
        )
        return ChainFit(chain.name, chain.plane, FitStatus.ALL_FIXED, bones, time.perf_counter() - t0)
    n = moving[0].angles.size - 1
    t = np.arange(n + 1) / n
    targets = [b.angles for b in moving]

    # Step 1, for each sense of rotation (common to the limb: the belts keep it), module by
    # module from the root; a fixed parent contributes no rotation.
    best_sense: tuple[float, list[_Module], bool, list[str]] | None = None
    for sense in (1, -1):
        mods: list[_Module] = []
        parent = np.zeros_like(t)
        messages: list[str] = []
        ok = True
        for bone, target in zip(moving, targets):
            k = _dominant_component(target[:-1])[0]
            speed = sense * int(min(max(k, 1), s.max_turns))
            mod, _, msg, conv = _fit_module(target, t, parent, speed, s)
            if not conv:
                messages.append(f"{bone.name}: {msg}")
            ok &= conv
            mods.append(mod)
            phi = _simulate_one(mod, t, parent) - mod.x[4]
            parent = phi - phi[0]
        mods, cost, msg, conv = _joint_fit(mods, targets, t, s, [False] * len(mods))
        if best_sense is None or cost < best_sense[0]:
            best_sense = (cost, mods, ok and conv, messages)
    assert best_sense is not None
    _, mods, ok, messages = best_sense
    sense = 1 if mods[0].speed > 0 else -1

    # Step 2: free speeds over repeated cycles, then floor/ceil branch and bound from the root.
    tr, _ = _repeat(targets[0], s.repeat_cycles)
    rep_targets = [_repeat(tg, s.repeat_cycles)[1] for tg in targets]
    free, _, _, _ = _joint_fit(mods, rep_targets, tr, s, [True] * len(mods))
    continuous = [_rms_deg(tg, o) for tg, o in zip(rep_targets, _simulate(free, tr))]
    free_speeds = [m.speed for m in free]
    best: tuple[float, list[_Module], bool, str] | None = None

    def branch(level: int, current: list[_Module]) -> None:
        nonlocal best
        if level == len(current):
            final, cost, msg2, conv2 = _joint_fit(current, targets, t, s, [False] * len(current))
            if best is None or cost < best[0]:
                best = (cost, final, conv2, msg2)
            return
        want = abs(current[level].speed)
        for whole in sorted({max(1, min(s.max_turns, math.floor(want))), max(1, min(s.max_turns, math.ceil(want)))}):
            trial = [_Module(m.x.copy(), m.branch, m.speed) for m in current]
            trial[level].speed = float(sense * whole)
            free_flags = [False] * (level + 1) + [True] * (len(trial) - level - 1)
            if any(free_flags):
                trial, _, _, _ = _joint_fit(trial, rep_targets, tr, s, free_flags)
            branch(level + 1, trial)

    branch(0, free)
    # The step-1 solution with its own whole speeds is a leaf too (the branch and bound must not lose it).
    step1, cost1, msg1, conv1 = _joint_fit(mods, targets, t, s, [False] * len(mods))
    assert best is not None
    if cost1 < best[0]:
        best = (cost1, step1, conv1, msg1)
    _, final, conv, msg = best
    if not conv:
        messages.append(f"final: {msg}")
    ok &= conv
    # Express each mechanism angle on the mocap's branch of 2 pi, for tables and plots.
    out = [tg - _wrap(tg - o) for tg, o in zip(targets, _simulate(final, t))]

    bones = []
    it = iter(zip(final, out, continuous, free_speeds))
    prev_turns = None
    for b in chain.bones:
        if b.fixed:
            bones.append(BoneFit(b.name, b.joint, b.range_deg, True, _fixed_rms(b.angles), _fixed_max(b.angles),
                                 _fixed_rms(b.angles), None, b.angles, np.full_like(b.angles, np.mean(b.angles))))
            continue
        mod, model, cont, free_speed = next(it)
        bb, cc, hh, th0, beta = (float(v) for v in mod.x)
        # The phases are free in the fit and can wander by whole turns (2.4e6 rad was seen on a walk-in/out clip,
        # which left a rocker and its link plate apart by float noise in every later pose): keep one turn.
        th0, beta = float(_wrap(th0)), float(_wrap(beta))
        turns = int(round(mod.speed))  # signed: the sense of rotation relative to the parent
        ratio = float(abs(turns) if prev_turns is None else turns / prev_turns)
        prev_turns = turns
        phi0 = float(output_angle(th0, bb, cc, 1.0, hh, mod.branch))
        mu = np.degrees(transmission_angle(_THETA_SAMPLES, bb, cc, 1.0, hh))
        module = ModuleFit(bb, cc, 1.0, hh, mod.branch, th0, phi0, beta, turns, ratio,
                           float(min(np.min(mu), np.min(180 - mu))), float(free_speed))
        bones.append(BoneFit(b.name, b.joint, b.range_deg, False, _rms_deg(b.angles, model),
                             float(np.degrees(np.max(np.abs(_wrap(b.angles - model))))), cont, module, b.angles,
                             model))
    status = FitStatus.OK if ok else FitStatus.NOT_CONVERGED
    return ChainFit(chain.name, chain.plane, status, tuple(bones), time.perf_counter() - t0, "; ".join(messages))


def _rms_deg(target: np.ndarray, model: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(_wrap(target[:-1] - model[:-1]) ** 2))))


def _fixed_rms(a: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean((a[:-1] - np.mean(a[:-1])) ** 2))))


def _fixed_max(a: np.ndarray) -> float:
    return float(np.degrees(np.max(np.abs(a - np.mean(a[:-1])))))


WORKERS_ENV = "CADGEN_FIT_WORKERS"


def default_workers() -> int:
    """Processes the fit uses unless told: ``CADGEN_FIT_WORKERS`` when it is set, else one per core.

    On a machine whose cores are busy already (two test processes on two cores), a pool only adds its start:
    3 s of CPU per solve of the walker, measured, for no gain in time.

    Raises:
        InputError: The variable is set to anything but a whole number of at least 1.
    """
    raw = os.environ.get(WORKERS_ENV, "").strip()
    if not raw:
        return os.cpu_count() or 1
    n = int(raw) if raw.isdecimal() else 0  # (isdigit would pass "²", which int() refuses)
    if n < 1:
        raise InputError(f"{WORKERS_ENV} must be a whole number of processes, at least 1 (it is {raw[:40]!r})")
    return n


def fit_motion(
    analysis: MotionAnalysis,
    settings: FitSettings | None = None,
    progress: Callable[[str], None] | None = None,
    workers: int | None = None,
) -> MotionFit:
    """Fit every limb of an analysed clip.

    Args:
        analysis: The analysis (one cycle of bone angles per limb).
        settings: Fit settings.
        progress: Called with a short message as each limb starts and ends.
        workers: Processes to fit limbs in parallel (default: :func:`default_workers`; 1 fits in this
            process).

    Raises:
        AnalysisError: The cycle is too short (fewer than 8 samples), or no
            bone of any limb moves.
    """
    n = analysis.cycle.period_frames
    if n < 8:
        raise AnalysisError(f"the cycle has only {n} frames; at least 8 are needed to fit a mechanism")
    if all(b.fixed for c in analysis.chains for b in c.bones):
        raise AnalysisError("no bone moves more than the fixed threshold: there is no motion to build")
    workers = max(1, min(workers if workers is not None else default_workers(), len(analysis.chains)))
    if workers == 1:
        chains = []
        for c in analysis.chains:
            if progress:
                progress(f"fitting {c.name} ...")
            fit = fit_chain(c, settings)
            if progress:
                progress(f"fitted {c.name} in {fit.time_s:.2f} s ({fit.status.value})")
            chains.append(fit)
        return MotionFit(tuple(chains), analysis.cycle.period_s, n)
    # The limbs are independent: fit them in parallel processes (same results, the fit is deterministic).
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if progress:
        progress(f"fitting {len(analysis.chains)} limbs on {workers} processes ...")
    results: dict[str, ChainFit] = {}
    from cadgen_base.procs import die_with_parent

    # Workers get SIGKILL from the kernel if this process is killed (no orphans fitting on for minutes).
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(fit_chain, c, settings): c.name for c in analysis.chains}
        for fut in as_completed(futures):
            fit = fut.result()
            results[fit.name] = fit
            if progress:
                progress(f"fitted {fit.name} in {fit.time_s:.2f} s ({fit.status.value})")
    return MotionFit(tuple(results[c.name] for c in analysis.chains), analysis.cycle.period_s, n)
