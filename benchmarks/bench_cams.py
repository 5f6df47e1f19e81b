"""Four-bars only against the per-joint choice of cam modules, side by side in one run (issue 14).

    python benchmarks/bench_cams.py [CLIP ...] [--variants]

For each clip (shipped names or BVH paths) and, with ``--variants``, each generated variant of it (speed,
amplitude, a frozen bone, an idle start, walk-in and walk-out, a tilted plane: ``tests/variants.py``), the design is
solved twice, ``fit.cams`` ``off`` and ``auto``, and the mechanism **as built** (whole teeth, stock pulleys, bars
cut; the whole mechanism simulated from the crank) is measured: bone RMS median and worst, parts, which joints
got a cam, and the seconds per limb of the fit and of the cam's layout. No solids are made (``cadgen build`` on
a design shows they pass the check).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))


def _measure(bvh: Path, cams: str, folder: Path) -> dict:
    from cadgen.api import solve

    d = folder / f"design_{cams}.json"
    # The sequential design (no joint optimisation: bench_codesign.py measures that) on both sides.
    d.write_text(json.dumps({"name": "bench", "motion": {"bvh": str(bvh)}, "fit": {"cams": cams, "codesign": "off"}}))
    t0 = time.perf_counter()
    sol = solve(d, fit_workers=1)
    total = time.perf_counter() - t0
    summary = sol.summary["summary"]  # (median and worst as built, over the moving bones)
    chosen = [f"{lb.name} {b}" for lb in sol.mechanism.limbs for b in (lb.cams or {})]
    limbs = len(sol.fit.chains)
    return {"median": summary.get("final_median_rms_deg", float("nan")),
            "worst": (summary.get("final_worst_rms_deg", float("nan")), summary.get("final_worst_bone", "")),
            "parts": len(sol.mechanism.parts), "cams": chosen,
            "fit_s": sol.timings["fit_s"] / limbs, "mech_s": sol.timings["cams_s"] / limbs, "total_s": total}


def main(argv: list[str] | None = None) -> int:
    from bench_generalisation import clip_cases

    from cadgen_base.errors import CadgenError

    ap = argparse.ArgumentParser()
    ap.add_argument("clips", nargs="*", default=["07_01", "002_01", "09_01", "23_15"])
    ap.add_argument("--variants", action="store_true", help="also every generated variant of each clip")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}")
    head = (f"{'clip':<8} {'case':<26} {'4-bar median':>12} {'worst':>6} {'parts':>5}   {'cams median':>11} "
            f"{'worst':>6} {'parts':>5}  {'fit s/limb':>10} {'cam s/limb':>10}  cams on")
    print(head)
    print("-" * len(head))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in args.clips:
            clip, cases = clip_cases(name, folder, args.variants)
            for label, bvh in cases:
                try:
                    off, on = _measure(bvh, "off", folder), _measure(bvh, "auto", folder)
                except CadgenError as exc:
                    print(f"{clip.stem:<8} {label:<26} refused: {exc.message[:90]}", flush=True)
                    continue
                # The cam's layout is the mechanism stage's extra time (its choice and its plan).
                cam_s = max(0.0, on["mech_s"] - off["mech_s"])
                print(f"{clip.stem:<8} {label:<26} {off['median']:>12.2f} {off['worst'][0]:>6.2f} {off['parts']:>5}   "
                      f"{on['median']:>11.2f} {on['worst'][0]:>6.2f} {on['parts']:>5}  {on['fit_s']:>10.2f} "
                      f"{cam_s:>10.2f}  {', '.join(on['cams']) or '-'}", flush=True)
    print("RMS: degrees, as built (the mechanism simulated from the crank), over the moving bones; parts: the "
          "mechanism's parts before the frame; cam s/limb: the extra seconds of the mechanism stage with cams, per "
          "limb")
    return 0


if __name__ == "__main__":
    sys.exit(main())
