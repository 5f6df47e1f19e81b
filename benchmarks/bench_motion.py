"""Motion fit: fidelity and time per limb on the shipped walks and run.

Side by side with a baseline like the team's first prototype: one
*unchained* four-bar per bone, one turn per cycle, Nelder-Mead with a
penalty for linkages that are not crank-rockers, on the same cycle.

    python benchmarks/bench_motion.py [CLIP ...]

Goals (issue 3): median bone RMS <= 6 deg and worst <= 12 deg on the shipped
walks and runs; <= 2 s per limb on this 2-core machine.
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from solver.analysis import analyze
from solver.bvh import read_bvh
from solver.fourbar import grashof_margins, output_angle
from solver.motion import fit_chain

CLIPS = Path(__file__).resolve().parent.parent / "examples" / "clips"
DEFAULT = ("07_01", "002_01", "09_01")


def baseline_bone(target: np.ndarray) -> float:
    """RMS (deg) of one unchained four-bar, Nelder-Mead from 8 starts (4 phases x 2 senses)."""
    best = np.inf
    for th0 in np.linspace(0, 2 * np.pi, 4, endpoint=False):
        for tgt in (target, -target):  # the two mounting senses
            z0 = np.array([0.3, 0.8, 1.0, th0, float(np.mean(tgt))])
            res = minimize(f_t, z0, args=(tgt,), method="Nelder-Mead",
                           options={"maxiter": 2000, "xatol": 1e-6, "fatol": 1e-10})
            best = min(best, res.fun)
    return float(np.degrees(np.sqrt(best)))


def f_t(z: np.ndarray, target: np.ndarray) -> float:
    n = target.size - 1
    t = np.arange(n + 1) / n
    b, c, h, th0, beta = z
    if min(b, c, h) <= 0:
        return 1e3
    pen = float(np.sum(np.minimum(grashof_margins(b, c, 1.0, h), 0) ** 2)) * 1e3
    model = output_angle(th0 + 2 * np.pi * t, b, c, 1.0, h, 1) + beta
    return float(np.mean(np.angle(np.exp(1j * (target - model))) ** 2)) + pen


def main(names: list[str]) -> None:
    print(f"machine: {platform.machine()}, CPython {platform.python_version()}")
    all_rms: list[float] = []
    for name in names or DEFAULT:
        a = analyze(read_bvh(CLIPS / f"{name}.bvh"))
        print(f"\n{name}: cycle {a.cycle.start}..{a.cycle.end} ({a.cycle.period_s:.3f} s)")
        print(f"  {'limb':<10} {'bone':<10} {'range':>6} {'cadgen RMS':>10} {'max':>6} {'m':>3} "
              f"{'baseline RMS':>12} {'limb s':>7}")
        for chain in a.chains:
            t0 = time.perf_counter()
            fit = fit_chain(chain)
            dt = time.perf_counter() - t0
            for k, b in enumerate(fit.bones):
                base = baseline_bone(b.target) if not b.fixed else float("nan")
                m = f"{b.module.turns:+d}" if b.module else "-"
                print(f"  {chain.name if k == 0 else '':<10} {b.name:<10} {b.range_deg:>5.0f}° {b.rms_deg:>9.2f}° "
                      f"{b.max_deg:>5.1f}° {m:>3} {base:>11.2f}° {dt if k == 0 else float('nan'):>7.2f}")
                if not b.fixed:
                    all_rms.append(b.rms_deg)
    print(f"\nall bones: median RMS {np.median(all_rms):.2f} deg, worst {max(all_rms):.2f} deg, n = {len(all_rms)}")


if __name__ == "__main__":
    main(sys.argv[1:])
