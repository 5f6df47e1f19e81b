"""``assembly.step``: the placed solids as a named, coloured assembly tree (opens in FreeCAD)."""

from __future__ import annotations

from pathlib import Path

from cadgen.cad import Placed, assembly_compound


def write_step(name: str, placed: list[Placed], path: Path) -> None:
    """Export the placed solids (automaton > limb > module > part) as STEP AP214."""
    import build123d as bd

    bd.export_step(assembly_compound(name, placed), path)
