"""The pinned CAD stack: build123d and cadquery import side by side on ONE OCP."""

import importlib.metadata as md
import math


def test_build123d_and_cadquery_share_one_ocp():
    import build123d as bd
    import cadquery as cq
    import OCP

    box = bd.Box(10, 20, 30)
    assert math.isclose(box.volume, 6000.0, rel_tol=1e-9)
    cyl = cq.Workplane("XY").circle(5).extrude(10).val()
    assert math.isclose(cyl.Volume(), math.pi * 25 * 10, rel_tol=1e-6)
    # One OCP: a build123d solid is a valid cadquery shape and vice versa.
    as_cq = cq.Shape.cast(box.wrapped)
    assert math.isclose(as_cq.Volume(), 6000.0, rel_tol=1e-9)
    as_bd = bd.Solid(cyl.wrapped)
    assert math.isclose(as_bd.volume, cyl.Volume(), rel_tol=1e-12)
    assert type(box.wrapped).__module__.startswith("OCP")
    assert OCP.__file__ is not None


def test_pinned_versions():
    assert md.version("build123d") == "0.12.0"
    assert md.version("cadquery") == "2.8.0"
    assert md.version("cadquery-ocp") == md.version("cadquery-ocp-novtk") == "7.9.3.1.1"


def test_boolean_between_libraries():
    import build123d as bd
    import cadquery as cq

    plate = bd.Box(40, 40, 3)
    hole = cq.Workplane("XY").circle(2.5).extrude(10, both=True).val()
    cut = plate - bd.Solid(hole.wrapped)
    assert math.isclose(cut.volume, 40 * 40 * 3 - math.pi * 2.5**2 * 3, rel_tol=1e-6)
