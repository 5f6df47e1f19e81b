"""The one exception tree of cadgen.

Every error a user can cause derives from :class:`CadgenError`. Each carries
where it is about (a file and line, or a field path in a design file), so the
CLI can print one line and exit with code 2 instead of a traceback.

The tree lives in the bottom layer (``cadgen_base``) so that the catalogue,
the solver and the CAD layer all raise from it without importing upward;
``cadgen`` re-exports it.
"""

from __future__ import annotations

from pathlib import Path


class CadgenError(Exception):
    """Base of all errors cadgen reports to its user.

    Args:
        message: What is wrong, in one sentence.
        file: The file the error is about, if any.
        line: 1-based line in ``file``, if known.
        field: Field path in a design file (e.g. ``motion.frames``), if any.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.file = str(file) if file is not None else None
        self.line = line
        self.field = field

    def __str__(self) -> str:
        where = ""
        if self.file is not None:
            where = _one_line(self.file, 300)
            if self.line is not None:
                where += f":{self.line}"
            where += ": "
        if self.field is not None:
            where += f"{_one_line(self.field, 120)}: "
        return f"{where}{_one_line(self.message, 600)}"


def _one_line(text: str, limit: int) -> str:
    """``text`` with control characters escaped and cut to ``limit``: an error is always one short line."""
    if text.isprintable() and len(text) <= limit:
        return text
    out = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)
    return out if len(out) <= limit else out[: limit - 3] + "..."


class InputError(CadgenError):
    """The user's input (a clip, a design file, a catalogue) is malformed."""


class BVHError(InputError):
    """A BVH file cannot be read: syntax, counts, numbers, channels."""


class DesignError(InputError):
    """A design file is not valid JSON or does not match the schema."""


class MechanismError(InputError):
    """A mechanism.json is malformed or inconsistent (schema, references, a linkage that cannot close)."""


class CatalogError(InputError):
    """A parts-catalogue table has a bad row, column or unit."""


class AnalysisError(CadgenError):
    """The motion cannot be analysed (no limbs found, no cycle, no motion)."""


class LimbNotFoundError(AnalysisError):
    """The skeleton's arms or legs cannot be identified."""


class CycleError(AnalysisError):
    """No motion cycle can be found in the clip (too short, not periodic)."""


class InfeasibleDesignError(CadgenError):
    """No mechanism satisfies the design's constraints."""


class CollisionError(CadgenError):
    """Parts of the assembly collide."""
