"""The fit's bar-ratio weight against what the mechanism replays as built, side by side in one run.

    python benchmarks/bench_bar_weight.py [CLIP ...] [--variants] [--weights 1e-4 3e-5 1e-5] [--parts-per-degree P]

The four-bar fit (:mod:`solver.motion`) adds ``fit.bar_ratio_weight * sum ln(x / g)^2`` over each module's bars
to the mean of ``sin^2(error / 2)``, to keep the modules' proportions buildable. For each clip (shipped names or
BVH paths) and, with ``--variants``, each generated variant of it (``tests/variants.py``), the design is solved at
each weight with every other setting at its default (cams and the joint optimisation on), and the mechanism **as
built** is measured: bone RMS median and worst over the moving bones, the figure's scale (mm per unit of the
fit's normalised bars), the parts and the number of cam modules. No solids are made.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))


def _measure(bvh: Path, weight: float, folder: Path, parts_per_degree: float | None = None) -> dict:
    from cadgen.api import solve

    d = folder / f"design_{weight:g}.json"
    fit = {"bar_ratio_weight": weight} | ({} if parts_per_degree is None else {"parts_per_degree": parts_per_degree})
    d.write_text(json.dumps({"name": "bench", "motion": {"bvh": str(bvh)}, "fit": fit}))
    sol = solve(d, fit_workers=1)
    summary = sol.summary["summary"]  # (median and worst as built, over the moving bones)
    cams = sum(len(lb.cams or {}) for lb in sol.mechanism.limbs)
    return {"median": summary.get("final_median_rms_deg", float("nan")),
            "worst": summary.get("final_worst_rms_deg", float("nan")), "scale": sol.layout.scale_mm,
            "parts": len(sol.mechanism.parts), "cams": cams, "fit_s": sol.timings["fit_s"] / len(sol.fit.chains)}


def main(argv: list[str] | None = None) -> int:
    from bench_generalisation import clip_cases

    from cadgen_base.errors import CadgenError

    ap = argparse.ArgumentParser()
    ap.add_argument("clips", nargs="*", default=["07_01", "002_01", "09_01", "23_15"])
    ap.add_argument("--variants", action="store_true", help="also every generated variant of each clip")
    ap.add_argument("--weights", nargs="+", type=float, default=[1e-4, 3e-5, 1e-5])
    ap.add_argument("--only", default="", help="run only the cases whose name contains this text")
    ap.add_argument("--parts-per-degree", type=float, default=None,
                    help="fit.parts_per_degree for every case (default: the design's default)")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}"
          + ("" if args.parts_per_degree is None else f"; fit.parts_per_degree {args.parts_per_degree:g}"))
    cols = "".join(f" | {w:<8g} median  worst scale parts cams" for w in args.weights)
    head = f"{'clip':<10} {'case':<26}{cols}"
    print(head)
    print("-" * len(head))
    totals: dict[float, list[dict]] = {w: [] for w in args.weights}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in args.clips:
            clip, cases = clip_cases(name, folder, args.variants)
            for label, bvh in cases:
                if args.only not in label:
                    continue
                row = f"{clip.stem:<10} {label:<26}"
                for w in args.weights:
                    try:
                        m = _measure(bvh, w, folder, args.parts_per_degree)
                    except CadgenError as exc:
                        row += f" | refused: {exc.message[:40]}"
                        continue
                    totals[w].append(m)
                    row += (f" | {'':<8} {m['median']:>6.2f} {m['worst']:>6.2f} {m['scale']:>5.1f} {m['parts']:>5}"
                            f" {m['cams']:>4}")
                print(row, flush=True)
    for w, ms in totals.items():
        if ms:
            print(f"weight {w:g}: {len(ms)} cases; median of medians {statistics.median(m['median'] for m in ms):.2f}, "
                  f"of worsts {statistics.median(m['worst'] for m in ms):.2f}; median <= 1.5 in "
                  f"{sum(m['median'] <= 1.5 for m in ms)}, worst <= 6 in {sum(m['worst'] <= 6 for m in ms)}, both in "
                  f"{sum(m['median'] <= 1.5 and m['worst'] <= 6 for m in ms)}; "
                  f"scale median {statistics.median(m['scale'] for m in ms):.1f} mm; fit "
                  f"{statistics.median(m['fit_s'] for m in ms):.2f} s per limb (median)")
    print("RMS: degrees, as built (the mechanism simulated from the crank), over the moving bones; scale: mm per unit "
          "of the fit's bars (the figure's size); parts: the mechanism's, before the frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
