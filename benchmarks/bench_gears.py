"""Spur gear solids: cadgen's gear (py_gearworks + phase + bore) side by side with py_gearworks alone.

    python benchmarks/bench_gears.py

The issue's goal is 0.1 s per z = 80 gear; py_gearworks alone was measured at
0.11 s on another machine. Both are timed here in one run, cold (no cache).
"""

from __future__ import annotations

import platform
import time

import build123d as bd


def main() -> None:
    import py_gearworks as pgw

    from cadgen.gears import GearSpec, gear_outline, gear_solid
    from cadgen.profiles import Hole
    from cadgen.cad import gear_part

    print(f"machine: {platform.machine()}, CPython {platform.python_version()}")
    pgw.SpurGear(number_of_teeth=20).build_part()  # warm-up: imports and JIT-free first call
    print(f"{'z':>3} {'py_gearworks s':>15} {'cadgen solid s':>15} {'cadgen outline s':>17} {'faces':>6} {'STEP MB':>8}")
    for z in (14, 40, 80):
        t = time.perf_counter()
        pgw.SpurGear(number_of_teeth=z, module=1.0, height=3.0, backlash=0.05).build_part()
        t_pgw = time.perf_counter() - t
        spec = GearSpec(z)
        gear_solid.cache_clear()
        gear_outline.cache_clear()
        t = time.perf_counter()
        solid = gear_part(spec, Hole(0, 0, 5.0, keyed=True), 0.2)
        t_ours = time.perf_counter() - t
        t = time.perf_counter()
        gear_outline(spec)
        t_out = time.perf_counter() - t
        bd.export_step(solid, "/tmp/_gear.step")
        import os

        print(f"{z:>3} {t_pgw:>15.3f} {t_ours:>15.3f} {t_out:>17.3f} {len(solid.faces()):>6} "
              f"{os.path.getsize('/tmp/_gear.step') / 1e6:>8.2f}")


if __name__ == "__main__":
    main()
