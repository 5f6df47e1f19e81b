"""cadgen: mechanical automata from motion capture.

The public API (:mod:`cadgen.api`): ``cadgen.solve(design)``, ``cadgen.build(solution_or_path, out)``,
``cadgen.check(...)`` and ``cadgen.run_survey(paths, out)``, imported on
first use so that ``import cadgen`` stays light. The CLI lives in :mod:`cadgen.cli`; the numerics in the
separate ``solver`` package. The exception tree is shared and re-exported here.
"""

from typing import Any

from cadgen_base.errors import (
    AnalysisError,
    BVHError,
    CadgenError,
    CatalogError,
    CollisionError,
    CycleError,
    DesignError,
    InfeasibleDesignError,
    InputError,
    LimbNotFoundError,
    MechanismError,
)

__version__ = "0.1.0"

_LAZY = {"solve": ("cadgen.api", "solve"), "build": ("cadgen.api", "build"), "check": ("cadgen.api", "check"),
         "Solution": ("cadgen.api", "Solution"), "BuildResult": ("cadgen.api", "BuildResult"),
         "CheckResult": ("cadgen.api", "CheckResult"), "run_survey": ("cadgen.survey", "run_survey"),
         "load_design": ("cadgen.design", "load_design"), "load_mechanism": ("cadgen.mechfile", "load_mechanism")}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'cadgen' has no attribute {name!r}")

__all__ = [
    "AnalysisError",
    "BuildResult",
    "CheckResult",
    "Solution",
    "build",
    "check",
    "load_design",
    "load_mechanism",
    "solve",
    "run_survey",
    "BVHError",
    "CadgenError",
    "CatalogError",
    "CollisionError",
    "CycleError",
    "DesignError",
    "InfeasibleDesignError",
    "InputError",
    "LimbNotFoundError",
    "MechanismError",
    "__version__",
]
