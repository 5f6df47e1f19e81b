"""One four-bar per joint against a cam per joint, side by side on the same joints (issue 14).

    python benchmarks/bench_modules.py [CLIP ...]

For every moving bone of each clip: the RMS error the solve's four-bar chain leaves (``cadgen solve``'s figure),
and the smallest plate cam with an oscillating roller follower (``solver.cam.design_cam``) that replays the
same angle within a 30 deg pressure angle, driven directly (1:1) and through a gear pair that turns the bone
2 or 3 times as far as the follower. The cam's input is the four-bar module's (one turn per cycle relative to
the parent link, the parent's fitted swing added), so the two are compared on one drive. Prints one row per bone
and, per clip, the median and worst bone RMS of the four-bar chain and of the best of both per joint. A third
candidate is measured at its floor: two oscillations summed (harmonics 1 and 2 of the cycle, as two modules at
one and two turns through a differential would make at best, before any linkage error): column ``sum 1+2``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    from solver.analysis import analyze
    from solver.bvh import read_bvh
    from solver.cam import CamStatus, design_cam, truncated
    from solver.motion import fit_motion

    clips = (argv if argv is not None else sys.argv[1:]) or ["07_01", "002_01", "09_01", "23_15"]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}")
    print(f"{'clip':<7} {'limb':<10} {'bone':<10} {'4-bar':>6} {'sum 1+2':>7}  {'cam 1:1':>14}  {'cam 2:1':>22}  "
          f"{'cam 3:1':>22}  s")
    for name in clips:
        a = analyze(read_bvh(ROOT / "examples" / "clips" / f"{name}.bvh"))
        fit = fit_motion(a, workers=1)
        four, best = [], []
        for chain in fit.chains:
            parent = None
            for bone in chain.bones:
                if bone.module is None:
                    parent = None
                    continue
                n = bone.target.size - 1
                turn = np.zeros(n + 1) if parent is None else parent.fitted - parent.fitted[0]
                sense = 1 if bone.module.turns > 0 else -1
                t0 = time.perf_counter()
                cells, rms = [], [bone.rms_deg]
                for ratio in (1.0, 2.0, 3.0):
                    d = design_cam(bone.target, turn, sense, ratio=ratio)
                    if d.status is CamStatus.OK:
                        rms.append(d.rms_deg)
                        cells.append(f"{d.rms_deg:5.2f} R{d.outer_radius_mm:4.0f} {d.max_pressure_deg:3.0f}°")
                    else:
                        cells.append({CamStatus.NO_GEOMETRY: f"none ({d.max_pressure_deg:.0f}°)",
                                      CamStatus.INPUT_REVERSES: "reverses"}[d.status])
                dt = time.perf_counter() - t0
                four.append(bone.rms_deg)
                best.append(min(rms))
                y = np.unwrap(bone.target)
                summed = float(np.degrees(np.sqrt(np.mean((y - truncated(y, 2))[:-1] ** 2))))
                print(f"{name:<7} {chain.name:<10} {bone.name:<10} {bone.rms_deg:6.2f} {summed:7.2f}  {cells[0]:>14}  "
                      f"{cells[1]:>22}  {cells[2]:>22}  {dt:.1f}", flush=True)
                parent = bone
        print(f"{name:<7} four-bar only: median {statistics.median(four):.2f}, worst {max(four):.2f} deg; "
              f"best of both per joint: median {statistics.median(best):.2f}, worst {max(best):.2f} deg\n")
    print("cells: RMS deg, outer radius mm, largest pressure angle; none: no size searched keeps the pressure "
          "angle under 30 deg (the best found in brackets); reverses: the parent swings faster than the cam turns")
    return 0


if __name__ == "__main__":
    sys.exit(main())
