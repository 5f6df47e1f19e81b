"""The design file (design.json): reading, validation and defaults.

The schema is ``cadgen/schemas/design.schema.json``. Every problem raises
:class:`~cadgen_base.errors.DesignError` naming the file, the line (where it can
be found) and the field path, e.g. ``design.json:4: motion.frames: end 40 is
before start 80``.
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema

from cadgen.inputs import check_name, field_path, load_json_file, snippet, strict_validator
from solver.analysis import DEFAULT_FIXED_THRESHOLD_RAD, AnalysisOptions
from cadgen_base.errors import DesignError
from solver.layout import LayoutSettings
from solver.motion import FitSettings


MAX_DESIGN_BYTES = 1 << 20  # a design is a few hundred bytes; a megabyte is generous and keeps validation fast


@lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The design file's JSON Schema."""
    return json.loads(resources.files("cadgen").joinpath("schemas/design.schema.json").read_text())


@lru_cache(maxsize=1)
def _validator() -> jsonschema.Draft202012Validator:
    return strict_validator(schema())


def _message(err: jsonschema.ValidationError) -> str:
    """The validator's message with the offending value cut short (it may be huge)."""
    inst = err.instance
    if err.validator in ("type", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "enum", "pattern",
                         "minLength", "maxLength", "minItems", "maxItems"):
        shown = snippet(inst) if isinstance(inst, str) else (
            repr(inst) if isinstance(inst, (int, float, bool)) and len(repr(inst)) <= 32 else
            f"a {'list' if isinstance(inst, list) else 'object' if isinstance(inst, dict) else type(inst).__name__}"
            + (f" of {len(inst)} items" if isinstance(inst, (list, dict)) else ""))
        rest = {
            "type": f"is not of type {err.validator_value!r}" + (
                " (write whole numbers without a decimal point)" if err.validator_value == "integer"
                and isinstance(inst, float) and inst.is_integer() else ""),
            "minimum": f"is less than the minimum of {err.validator_value}",
            "maximum": f"is greater than the maximum of {err.validator_value}",
            "exclusiveMinimum": f"must be greater than {err.validator_value}",
            "exclusiveMaximum": f"must be less than {err.validator_value}",
            "enum": f"is not one of {err.validator_value!r}",
            "pattern": "does not match the allowed pattern",
            "minLength": "is too short", "maxLength": f"is longer than {err.validator_value} characters",
            "minItems": f"has fewer than {err.validator_value} items",
            "maxItems": f"has more than {err.validator_value} items",
        }[err.validator]
        return f"{shown} {rest}"
    return err.message if len(err.message) <= 200 else err.message[:200] + "..."


@dataclass(frozen=True)
class Design:
    """A validated design.

    Attributes:
        path: The design file.
        name: The automaton's name.
        bvh: The clip, resolved against the design file's folder.
        analysis: Settings of the analysis stage.
        fit: Settings of the motion fit.
        layout: Settings of the layout.
        fabrication: Settings for making the parts.
        raw: The document as read.
    """

    path: Path
    name: str
    bvh: Path
    analysis: AnalysisOptions
    fit: FitSettings
    layout: LayoutSettings
    fabrication: Any
    raw: dict[str, Any]


def _line_of(text: str, path: list[str | int]) -> int | None:
    """Best-effort line of a field: follow each key's next occurrence in the text."""
    pos = 0
    found = None
    for part in path:
        if isinstance(part, int):
            continue
        m = re.compile(r'"' + re.escape(str(part)) + r'"\s*:').search(text, pos)
        if not m:
            break
        pos = m.end()
        found = text.count("\n", 0, m.start()) + 1
    return found


def load_design(path: str | Path) -> Design:
    """Read and validate a design file.

    Args:
        path: The design file.

    Returns:
        The design with defaults filled in.

    Raises:
        DesignError: Not JSON, not matching the schema, or inconsistent
            (frames reversed, clip missing).
    """
    p = Path(path)
    text, doc = load_json_file(p, MAX_DESIGN_BYTES, "design file", DesignError)
    # The first errors in document order are enough to report the shallowest one; a huge list can make
    # millions of them.
    errors = sorted(itertools.islice(_validator().iter_errors(doc), 200),
                    key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        err = errors[0]
        where = list(err.absolute_path)
        message = _message(err)
        if err.validator == "additionalProperties" and isinstance(err.instance, dict):
            allowed = set(err.schema.get("properties", {}))
            extra = sorted(set(err.instance) - allowed)
            if extra:
                where = where + [extra[0]]
                message = f"unknown key {snippet(extra[0])}; allowed: {', '.join(sorted(allowed))}"
        elif err.validator == "required":
            missing = re.findall(r"'([^']+)' is a required property", err.message)
            if missing:
                message = f"missing required key {missing[0]!r}"
        raise DesignError(message, file=p, line=_line_of(text, where), field=field_path(where))
    check_name(doc["name"], file=p, field="name", error=DesignError)
    motion = doc["motion"]
    frames = motion.get("frames")
    if frames is not None and frames[1] <= frames[0]:
        raise DesignError(
            f"end {frames[1]} is before start {frames[0]}" if frames[1] < frames[0] else f"start and end are both {frames[0]}",
            file=p, line=_line_of(text, ["motion", "frames"]), field="motion.frames",
        )
    for sec, key in (("motion", "bvh"), ("layout", "catalog"), ("fabrication", "catalog")):
        value = doc.get(sec, {}).get(key)
        if isinstance(value, str) and ("\x00" in value or len(value.encode()) > 4000):
            raise DesignError("the path contains a NUL byte" if "\x00" in value else "the path is too long",
                              file=p, line=_line_of(text, [sec, key]), field=f"{sec}.{key}")
    bvh = (p.parent / motion["bvh"]).resolve()
    try:
        found = bvh.is_file()
    except (OSError, ValueError):
        found = False
    if not found:
        raise DesignError(f"clip not found: {bvh}", file=p, line=_line_of(text, ["motion", "bvh"]), field="motion.bvh")
    analysis = AnalysisOptions(
        frames=tuple(frames) if frames is not None else None,
        limbs={k: tuple(v) for k, v in motion.get("limbs", {}).items()} or None,
        planes=dict(motion.get("planes", {})) or None,
        fixed_threshold_rad=float(motion.get("fixed_threshold_rad", DEFAULT_FIXED_THRESHOLD_RAD)),
        skip_reference=bool(motion.get("skip_reference", True)),
        source=str(p),
    )
    fit = FitSettings(**doc.get("fit", {}))
    lay = dict(doc.get("layout", {}))
    if "weights" in lay:
        w = lay.pop("weights")
        lay["weights"] = (w.get("proportions", 5.0), w.get("symmetry", 5.0), w.get("belt_slack", 1.0),
                          w.get("size", 1.0))
    if "catalog" in lay:
        cat = (p.parent / lay["catalog"]).resolve()
        if not cat.is_dir():
            raise DesignError(f"catalogue folder not found: {cat}", file=p, line=_line_of(text, ["layout", "catalog"]),
                              field="layout.catalog")
        lay["catalog"] = str(cat)
    if lay.get("min_teeth", 14) > lay.get("max_teeth", 80):
        raise DesignError("min_teeth is above max_teeth", file=p, line=_line_of(text, ["layout", "min_teeth"]),
                          field="layout.min_teeth")
    fab = dict(doc.get("fabrication", {}))
    if "gear_module_mm" in fab:
        lay["gear_module_mm"] = fab.pop("gear_module_mm")
    if "catalog" in fab:
        cat = (p.parent / fab["catalog"]).resolve()
        if not cat.is_dir():
            raise DesignError(f"catalogue folder not found: {cat}", file=p,
                              line=_line_of(text, ["fabrication", "catalog"]), field="fabrication.catalog")
        fab["catalog"] = lay["catalog"] = str(cat)
    layout = LayoutSettings(**lay)
    if "clearance_mm" in lay:  # refused now, not after the fit: the layers keep no more than their washers
        from parts_catalog import load_catalog
        from solver.mechanism.build import clearance_error, layer_gap

        gap = layer_gap(load_catalog(layout.catalog))
        if gap > 0 and layout.clearance_mm > gap + 1e-9:
            raise DesignError(clearance_error(layout.clearance_mm, gap), file=p,
                              line=_line_of(text, ["layout", "clearance_mm"]), field="layout.clearance_mm")
    from cadgen.fabrication import Fabrication

    fabrication = Fabrication(**fab)
    layout = fabricated_layout(layout, fabrication)
    wall = (fabrication.bar_width_mm - fabrication.pin_diameter_mm) / 2
    if fabrication.kerf_mm >= wall:
        raise DesignError(f"kerf {fabrication.kerf_mm} mm would cut through the {wall:g} mm wall round a "
                          f"{fabrication.pin_diameter_mm:g} mm pin in a {fabrication.bar_width_mm:g} mm bar",
                          file=p, line=_line_of(text, ["fabrication", "kerf_mm"]), field="fabrication.kerf_mm")
    if fabrication.sheet is not None:
        from parts_catalog import load_catalog

        try:
            load_catalog(fabrication.catalog).sheet(fabrication.sheet)
        except (KeyError, Exception) as exc:  # noqa: BLE001 - reported as a design error
            raise DesignError(f"sheet {fabrication.sheet!r}: {exc}", file=p,
                              line=_line_of(text, ["fabrication", "sheet"]), field="fabrication.sheet") from None
    return Design(p, doc["name"], bvh, analysis, fit, layout, fabrication, doc)


def design_for_clip(clip: str | Path, name: str, fixed_threshold_rad: float = DEFAULT_FIXED_THRESHOLD_RAD) -> Design:
    """A design with every default for one clip (what ``cadgen survey`` solves each clip with).

    Raises:
        DesignError: ``name`` is not a valid name.
    """
    from cadgen.fabrication import Fabrication

    check_name(name, field="name", error=DesignError)
    bvh = Path(clip).resolve()
    return Design(bvh, name, bvh, AnalysisOptions(fixed_threshold_rad=fixed_threshold_rad, source=str(bvh)),
                  FitSettings(), fabricated_layout(LayoutSettings(), Fabrication()), Fabrication(),
                  {"name": name, "motion": {"bvh": str(bvh)}})


def fabricated_layout(layout: LayoutSettings, fabrication: Any) -> LayoutSettings:
    """The layout settings with the bars as they will be cut: their width and their ends' bosses (the
    layout's clearances round the pivots are kept from them)."""
    import dataclasses

    return dataclasses.replace(layout, bar_width_mm=fabrication.bar_width_mm,
                               bar_end_radius_mm=fabrication.bar_end_radius_mm,
                               plate_width_mm=fabrication.plate_width_mm)
