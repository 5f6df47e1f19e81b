"""The whole `cadgen build` of a shipped example, as a user runs it: wall time and the build's timings.

    python benchmarks/bench_build.py [EXAMPLE ...] [--runs N]

Each run is a fresh process (``cadgen build examples/NAME/design.json --json
--quiet --out <tmp>``), so Python's start-up and the CAD imports count. Goal
(issue 7): the walker within 30 s. Prints each run and the median per stage.
DXF/sheets and the preview run in a child process beside the solids, STEP,
picture and check, so the stages add up to more than the total.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("examples", nargs="*", default=["walker"])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    exe = Path(sys.executable).with_name("cadgen")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cadgen"]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}")
    for name in args.examples:
        design = ROOT / "examples" / name / "design.json"
        walls, stages = [], {}
        for k in range(args.runs):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                run = subprocess.run([*cmd, "build", str(design), "--json", "--quiet", "--out", f"{tmp}/{name}"],
                                     capture_output=True, text=True, cwd=ROOT)
                wall = time.perf_counter() - t0
            if run.returncode not in (0, 1):
                sys.exit(f"{name}: cadgen build failed:\n{run.stderr[-2000:]}")
            fig = json.loads(run.stdout)
            walls.append(wall)
            for key, v in fig["timings"].items():
                stages.setdefault(key, []).append(v)
            print(f"{name} run {k + 1}: wall {wall:.1f} s, build total {fig['timings']['total_s']:.1f} s")
        med = {k: statistics.median(v) for k, v in stages.items()}
        print(f"{name}: median wall {statistics.median(walls):.1f} s (min {min(walls):.1f}, max {max(walls):.1f}) "
              f"over {args.runs} runs; goal 30 s")
        print("  " + ", ".join(f"{k[:-2]} {v:.1f}" for k, v in med.items() if v >= 0.05))


if __name__ == "__main__":
    main()
