"""New motions made from the shipped clips build a collision-free mechanism, or are refused in one line.

A small sample runs here; ``benchmarks/bench_generalisation.py`` runs the whole set and prints a table.
"""

from __future__ import annotations

import pytest
from conftest import clip_path
from variants import frozen, idle_start, speed, write_variant

from cadgen.collide import check_collisions
from cadgen.design import load_design
from cadgen.fabrication import Fabrication

CASES = [
    ("07_01", frozen("LeftArm")),  # a fixed root bone: its link used to sit inside the body plate (2 collisions)
    ("09_01", idle_start(1.0)),  # a still second first: the "cycle" used to be that second (no motion)
    ("002_01", speed(1.5)),
]


@pytest.mark.parametrize("name,variant", CASES, ids=[f"{n}-{v.name}" for n, v in CASES])
def test_variant_solves_and_turns_without_a_collision(tmp_path, name, variant):
    from cadgen.api import solve

    design = load_design(write_variant(clip_path(name), variant, tmp_path))
    sol = solve(design)
    assert sol.ok and sol.mechanism is not None
    rep = check_collisions(sol.mechanism, Fabrication(), 24)
    assert rep.ok, [(c.a, c.b) for c in rep.collisions]
    assert rep.min_clearance_mm >= 0.5
    worst = max(v for bones in sol.final.values() for v in bones.values())
    assert worst < 20.0, sol.final
