"""Survey throughput: clips per minute at the analyze and solve stages, serial and on a Dask LocalCluster.

Clips are byte-distinct copies of the shipped CMU clips (a trailing blank line each, so each has its own
content hash and nothing comes from the cache; the work per copy is that of the original). Each run gets a
fresh output folder. Dask's own cost per task is measured apart: many no-op tasks on a warm cluster.

    python benchmarks/bench_survey.py [--analyze 40] [--solve 4]
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cadgen.survey import SurveySettings, run_survey  # noqa: E402

CLIPS = sorted((ROOT / "examples" / "clips").glob("*.bvh"))
PERIODIC = [c for c in CLIPS if c.stem != "005_03"]  # the dance has no cycle and fits slowly; not a typical clip


def library(folder: Path, n: int, sources: list[Path]) -> Path:
    folder.mkdir(parents=True)
    for k in range(n):
        src = sources[k % len(sources)]
        (folder / f"{src.stem}_{k:03d}.bvh").write_bytes(src.read_bytes() + b"\n" * (k + 1))
    return folder


def timed(lib: Path, out: Path, stage: str, workers: int) -> tuple[float, str]:
    t0 = time.perf_counter()
    res = run_survey([lib], out, SurveySettings(stage=stage), workers=workers)
    wall = time.perf_counter() - t0
    bad = [r for r in res.rows if r["outcome"] == "failed"]
    assert not bad, bad[0]["reason"]
    return wall, res.engine


def dask_overhead(tasks: int = 400) -> tuple[float, float]:
    """Cluster start-up (s) and wall time per no-op task (ms) on a warm 2-worker LocalCluster (as the survey's)."""
    import dask
    from dask.distributed import Client, LocalCluster

    from cadgen.survey import QUIET_WORKERS

    t0 = time.perf_counter()
    with dask.config.set(QUIET_WORKERS), LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        start = time.perf_counter() - t0
        client.gather(client.map(abs, range(20), pure=False))  # warm up
        t0 = time.perf_counter()
        client.gather(client.map(abs, range(tasks), pure=False))
        per_task = (time.perf_counter() - t0) / tasks * 1000
    return start, per_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--analyze", type=int, default=40, help="clips at the analyze stage")
    ap.add_argument("--solve", type=int, default=4, help="clips at the solve stage")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        start, per_task = dask_overhead()
        print(f"Dask LocalCluster(2): start-up {start:.1f} s; {per_task:.2f} ms per no-op task (400 tasks, warm)")
        for stage, n, sources in (("analyze", args.analyze, CLIPS), ("solve", args.solve, PERIODIC)):
            if n <= 0:
                continue
            lib = library(t / f"lib_{stage}", n, sources)
            for workers in (1, 2):
                wall, engine = timed(lib, t / f"out_{stage}_{workers}", stage, workers)
                print(f"{stage:<8} {n:>3} clips, {engine:<24} {wall:7.1f} s wall  {60 * n / wall:7.1f} clips/min "
                      f"({wall / n:.2f} s a clip)")


if __name__ == "__main__":
    main()
