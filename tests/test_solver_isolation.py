"""solver/ is numerics only: importing all of it pulls in no CAD or plotting package."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import solver

FORBIDDEN = ("build123d", "cadquery", "OCP", "ezdxf", "manifold3d", "matplotlib", "cadgen")


def test_solver_imports_no_cad_package():
    modules = [m.name for m in pkgutil.walk_packages(solver.__path__, "solver.")]
    assert "solver.bvh" in modules and "solver.analysis" in modules
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        f"bad = sorted(k for k in sys.modules if k.split('.')[0] in {FORBIDDEN!r})\n"
        "print(','.join(bad))\n"
    )
    root = Path(solver.__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, check=True)
    assert out.stdout.strip() == "", f"solver imported: {out.stdout.strip()}"


def test_the_check_would_catch_a_cad_import():
    # The same probe flags a module that does import a CAD package.
    code = "import sys, build123d\nprint(any(k.split('.')[0] == 'build123d' for k in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
