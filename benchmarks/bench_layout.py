"""Layout MIP: size and time per figure, PuLP's bundled CBC side by side with HiGHS.

    python benchmarks/bench_layout.py [CLIP ...]

Goal (issue 4): under 0.5 s per figure (the paper: ~100 s with Gurobi for
360 binaries). HiGHS runs only where ``highspy`` is installed (it is not a
dependency).
"""

from __future__ import annotations

import importlib.util
import platform
import sys
import warnings
from pathlib import Path

from solver.analysis import analyze
from solver.bvh import read_bvh
from solver.layout import LayoutSettings, solve_layout
from solver.mechanism import build_mechanism, final_fidelity
from solver.motion import fit_motion

CLIPS = Path(__file__).resolve().parent.parent / "examples" / "clips"


def main(names: list[str]) -> None:
    warnings.simplefilter("ignore", DeprecationWarning)
    solvers = ["cbc"] + (["highs"] if importlib.util.find_spec("highspy") else [])
    print(f"machine: {platform.machine()}, CPython {platform.python_version()}; solvers: {', '.join(solvers)}")
    print(f"{'clip':<8} {'solver':<6} {'vars':>5} {'binary':>6} {'cons':>5} {'best s':>7} {'objective':>10} "
          f"{'worst fidelity loss deg':>24}")
    for name in names or ["07_01", "002_01", "09_01", "23_15"]:
        a = analyze(read_bvh(CLIPS / f"{name}.bvh"))
        fit = fit_motion(a)
        for sv in solvers:
            times = []
            for _ in range(5):
                lay = solve_layout(a, fit, LayoutSettings(solver=sv))
                times.append(lay.time_s)
            final = final_fidelity(build_mechanism(name, a, fit, lay), fit)
            loss = max(final[c.name][b.name] - b.rms_deg for c in fit.chains for b in c.bones)
            print(f"{name:<8} {sv:<6} {lay.variables:>5} {lay.binaries:>6} {lay.constraints:>5} {min(times):>7.3f} "
                  f"{lay.objective:>10.3f} {loss:>24.4f}")


if __name__ == "__main__":
    main(sys.argv[1:])
