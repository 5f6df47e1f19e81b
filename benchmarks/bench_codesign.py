"""The joint motion and layout optimisation against the sequential design (issue 14), in one solve per case.

    python benchmarks/bench_codesign.py [CLIP ...] [--variants]

For each clip (shipped names or BVH paths) and, with ``--variants``, each generated variant of it (those of
``bench_generalisation.py``), the design is solved once with ``fit.codesign`` ``auto``: its round 0 is the
sequential design (the fit, then the layout, then the cams), its kept round the one built. Printed per case: the
status, both designs' bone RMS median and worst as built, the scale, the objective E, the joints with a cam, the
seconds of the whole solve and of the cam planning in it; then the totals.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))


def main(argv: list[str] | None = None) -> int:
    from bench_generalisation import cases, clip_path
    from variants import write_variant

    from cadgen.api import solve
    from cadgen_base.errors import CadgenError

    ap = argparse.ArgumentParser()
    ap.add_argument("clips", nargs="*", default=["07_01", "002_01", "09_01", "23_15"])
    ap.add_argument("--variants", action="store_true", help="also every generated variant of each clip")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}")
    print(f"{'case':<44} {'status':<9} {'median':>12} {'worst':>13} {'scale':>13} {'E':>15} {'s':>5} {'cam s':>5}  "
          "cams built / what was tried")
    gains: list[tuple[str, float, float, float, float]] = []
    counts: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.clips:
            clip = clip_path(name)
            todo = [(clip.stem, None)] + ([(f"{clip.stem} {v.name}", v) for v in cases(clip)] if args.variants else [])
            for label, v in todo:
                if v is None:
                    design = Path(tmp) / f"{clip.stem}.json"
                    design.write_text(json.dumps({"name": "bench", "motion": {"bvh": clip.as_posix()},
                                                  "fit": {"codesign": "auto"}}))
                else:
                    design = write_variant(clip, v, Path(tmp), {"codesign": "auto"})
                t0 = time.perf_counter()
                try:
                    sol = solve(design, fit_workers=1)
                except CadgenError as exc:
                    counts["refused"] = counts.get("refused", 0) + 1
                    print(f"{label[:44]:<44} {'refused':<9} {exc.message[:90]}")
                    continue
                co = sol.codesign
                r0, rk = co.rounds[0], co.chosen
                counts[co.status.value] = counts.get(co.status.value, 0) + 1
                tried = "; ".join(r.note for r in co.rounds[1:])
                print(f"{label[:44]:<44} {co.status.value:<9} {r0.median_deg:5.2f}->{rk.median_deg:5.2f} "
                      f"{r0.worst_deg:5.2f}->{rk.worst_deg:5.2f} {r0.scale_mm:5.2f}->{rk.scale_mm:5.2f} "
                      f"{r0.objective:6.1f}->{rk.objective:6.1f} {time.perf_counter() - t0:5.1f} "
                      f"{co.timings['cams_s']:5.1f}  {', '.join(rk.cams) or '-'}" + (f" / {tried}" if tried else ""),
                      flush=True)
                if co.status.value == "improved":
                    gains.append((label, r0.median_deg - rk.median_deg, r0.worst_deg - rk.worst_deg,
                                  rk.scale_mm / r0.scale_mm, co.gain))
    print("totals: " + ", ".join(f"{k} {n}" for k, n in sorted(counts.items())))
    if gains:
        print(f"improved cases: median bone RMS lower by {statistics.median(g[1] for g in gains):.2f} deg "
              f"(median; {min(g[1] for g in gains):.2f}-{max(g[1] for g in gains):.2f}), worst lower by "
              f"{min(g[2] for g in gains):.2f}-{max(g[2] for g in gains):.2f} deg, scale x"
              f"{min(g[3] for g in gains):.2f}-{max(g[3] for g in gains):.2f}, E lower by "
              f"{min(g[4] for g in gains):.1f}-{max(g[4] for g in gains):.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
