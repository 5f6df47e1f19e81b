"""The mechanism: the typed model (:mod:`.model`), built from the solve (:mod:`.build`), judged (:mod:`.fidelity`).

``mechanism.json`` is :meth:`Mechanism.dumps`; read it back with :meth:`Mechanism.from_json` (the CAD
layer reads files through :func:`cadgen.mechfile.load_mechanism`, which checks them first).
"""

from typing import Any

from solver.mechanism.model import (
    SCHEMA_VERSION,
    Axle,
    Bar,
    BasePlate,
    RubberFoot,
    BearingPlate,
    Belt,
    BeltDrive,
    BevelPair,
    Body,
    BoneFidelity,
    Cam,
    CamFit,
    CamPlate,
    Collar,
    Pin,
    Spacer,
    CouplerBar,
    Crank,
    CrankBar,
    CrankHandle,
    Cycle,
    Drive,
    Fixed,
    Follower,
    FourBar,
    Idler,
    Joint,
    LaserPart,
    LayoutSummary,
    Limb,
    LimbLink,
    Link,
    LinkPlate,
    Mechanism,
    Mesh,
    ModuleFit,
    Mount,
    Nut,
    Part,
    Pulley,
    Rigid,
    RodFitting,
    RockerBar,
    Roller,
    Sheet,
    SpurGear,
    SpurGearPair,
    StockPart,
    Stud,
    TieRod,
    Washer,
    holds_place,
    keyed,
    turns_with_axle,
)

_LAZY = {"build_mechanism": "build", "attach_fidelity": "fidelity", "final_fidelity": "fidelity"}


def __getattr__(name: str) -> Any:
    # The builder pulls in the analysis and the layout (scipy, PuLP); the model alone is light.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"solver.mechanism.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'solver.mechanism' has no attribute {name!r}")


def dumps(mech: Mechanism) -> str:
    """The mechanism as canonical JSON text (same mechanism, same bytes)."""
    return mech.dumps()


__all__ = [
    "SCHEMA_VERSION", "Axle", "Bar", "BasePlate", "BearingPlate", "Nut", "RodFitting", "TieRod", "Washer", "RubberFoot", "Belt", "BeltDrive", "BevelPair", "Body", "BoneFidelity", "Collar", "Pin", "Spacer", "Idler", "Stud",
    "CouplerBar", "Crank", "CrankBar", "CrankHandle", "Cycle", "Drive", "Fixed", "FourBar", "Joint", "LaserPart",
    "LayoutSummary", "Limb", "LimbLink", "Link", "LinkPlate", "Mechanism", "Mesh", "ModuleFit", "Mount", "Part",
    "Pulley", "Rigid", "RockerBar", "Sheet", "SpurGear", "SpurGearPair", "StockPart", "attach_fidelity", "holds_place", "keyed", "turns_with_axle",
    "Cam", "CamFit", "CamPlate", "Follower", "Roller", "build_mechanism", "dumps", "final_fidelity"]
