"""Mass, centre of mass and crank torque: checked on solids with a known answer and on the walker."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import build123d as bd
import numpy as np
import pytest

from cadgen.cad import Instance
from cadgen.collide import _manifold
from cadgen.statics import G, statics


def _turning_weight(n: int = 72, arm: float = 50.0):
    """A 10 mm steel cube on a crank of radius ``arm`` about the body's y axis, starting level."""
    c = 2 * math.pi * np.arange(n) / n
    m = np.zeros((n, 4, 4))
    m[:, 0, 0] = m[:, 1, 1] = m[:, 2, 2] = m[:, 3, 3] = 1.0
    m[:, 0, 3], m[:, 2, 3] = arm * np.cos(c), arm * np.sin(c)
    cube = bd.Box(10, 10, 10)
    return Instance("w", None, "crank", "pin", cube, m, None, None), _manifold(cube), c


def test_a_weight_on_a_crank_needs_m_g_r_cos():
    inst, man, c = _turning_weight()
    mech = SimpleNamespace(crank=SimpleNamespace(sense=1), get_part=lambda _pid: None)
    st = statics(mech, [inst], [man], "birch_plywood")
    m = 1000.0 * 1e-9 * 7850  # a steel 'pin' of 1000 mm^3
    assert st.mass_kg == pytest.approx(m, rel=1e-3)
    assert st.com_mm[:, 2] == pytest.approx(50.0 * np.sin(c), abs=1e-6)
    # dE/dc = m g r cos(c) (N mm: kg * m/s^2 * mm), within the central difference's error.
    assert st.torque_nmm == pytest.approx(m * G * 50.0 * np.cos(c), rel=2e-3, abs=1e-4)
    assert st.peak_torque_nmm == pytest.approx(1.3 * m * G * 50.0, rel=2e-3)


def test_the_walker_weighs_what_its_parts_do(walker_solution):
    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.fabrication import Fabrication
    from solver.kinematics import simulate

    mech = walker_solution.mechanism
    inst = part_instances(mech, Fabrication(), simulate(mech, 2 * math.pi * np.arange(12) / 12))
    mans = part_manifolds(inst)
    st = statics(mech, inst, mans, mech.sheet.material)
    assert 0.2 < st.mass_kg < 3.0 and np.all(np.isfinite(st.com_mm)) and np.all(np.isfinite(st.torque_nmm))
    # Gravity does no net work over a whole turn: the torque averages to zero.
    assert abs(st.torque_nmm.mean()) < 0.05 * np.abs(st.torque_nmm).max()
    doc = st.to_dict()
    assert doc["peak_crank_torque_nmm"] > 0 and doc["mass_kg"] == pytest.approx(sum(st.masses_kg.values()))


def test_a_bought_part_without_a_material_is_refused():
    # Weighed as the sheet's plywood, a steel part would make the centre of mass and torque quietly wrong.
    inst, man, _ = _turning_weight()
    mech = SimpleNamespace(crank=SimpleNamespace(sense=1), get_part=lambda _pid: None)
    with pytest.raises(KeyError, match="no material for gadget"):
        statics(mech, [dataclasses.replace(inst, kind="gadget")], [man], "birch_plywood")
