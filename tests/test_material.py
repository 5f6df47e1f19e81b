"""Laser parts are strong enough in 3 mm plywood by default, and a setting that makes one weak is refused."""

from __future__ import annotations

import pytest

from cadgen.cad import laser_profiles
from cadgen.fabrication import Fabrication
from cadgen.material import thinnest_wall, tooth_tip
from cadgen.profiles import Hole, bar
from cadgen.gears import GearSpec, gear_outline
from cadgen.profiles import Profile
from solver.mechanism import SpurGear


def test_a_hole_near_the_edge_is_measured():
    # A 3 mm hole 2 mm from the end of an 8 mm bar's round end: 4 - 1.5 - ... measured on the part.
    p = bar("b", 20.0, 8.0, [Hole(0.0, 0.0, 3.0), Hole(20.0, 0.0, 3.0)])
    assert thinnest_wall(p, 0.0, 0.0) == pytest.approx(2.5, abs=0.02)
    assert thinnest_wall(p, 0.0, 1.0) == pytest.approx(2.0, abs=0.02)


def test_the_tip_of_a_gear_grows_with_its_module():
    tips = []
    for m in (1.0, 1.75):
        spec = GearSpec(14, m, 3.0)
        prof = Profile("g", [(float(x), float(y), 0.0) for x, y in gear_outline(spec)], (), "gear", True)
        tips.append(tooth_tip(prof, 14, spec.tip_radius, 0.0))
    assert 0.4 < tips[0] < 0.8 and tips[1] > 1.0 and tips[1] / tips[0] == pytest.approx(1.75, rel=0.1)


def test_the_walker_meets_the_default_minimums(walker_solution):
    from cadgen.outputs import _check_strength

    mech = walker_solution.mechanism
    fab = Fabrication()
    fig = _check_strength(mech, laser_profiles(mech, fab), fab)
    assert fig["thinnest_wall_mm"] >= 2.5 - 1e-6 and fig["smallest_tooth_tip_mm"] >= 1.0
    assert all(g.module_mm == 1.75 for g in mech.parts_of(SpurGear))


def test_weak_parts_are_refused_naming_the_setting(walker_solution):
    from cadgen.outputs import _check_strength
    from cadgen_base.errors import InfeasibleDesignError

    mech = walker_solution.mechanism
    strict = Fabrication(min_tooth_tip_mm=2.0)
    with pytest.raises(InfeasibleDesignError, match="min_tooth_tip_mm") as e:
        _check_strength(mech, laser_profiles(mech, strict), strict)
    assert e.value.field == "fabrication.gear_module_mm"
    thin = Fabrication(min_wall_mm=1.0)  # bosses sized for 1 mm, then asked for 2.5 mm
    with pytest.raises(InfeasibleDesignError, match="min_wall_mm"):
        _check_strength(mech, laser_profiles(mech, thin), Fabrication(min_wall_mm=2.5))


def test_a_pin_setting_the_pins_do_not_have_is_refused(walker_solution):
    from cadgen_base.errors import DesignError

    mech = walker_solution.mechanism
    Fabrication().check(mech)
    with pytest.raises(DesignError, match="pins") as e:
        Fabrication(pin_diameter_mm=4.0).check(mech)
    assert e.value.field == "fabrication.pin_diameter_mm"
