"""cadgen's solver core: numerics only (numpy, scipy, pulp).

This package never imports a CAD package (build123d, cadquery, OCP) nor a
plotting one; ``tests/test_solver_isolation.py`` proves it in a subprocess.
"""

__all__ = ["analysis", "bvh", "fourbar", "kinematics", "layout", "mechanism", "motion", "skeleton"]
