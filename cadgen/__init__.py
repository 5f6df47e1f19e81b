"""cadgen: mechanical automata from motion capture.

The CLI lives in :mod:`cadgen.cli`; the numerics in the separate ``solver``
package. The exception tree is shared and re-exported here.
"""

from solver.errors import (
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

__all__ = [
    "AnalysisError",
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
