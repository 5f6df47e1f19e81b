"""Strict reading of cadgen's JSON inputs (design.json, mechanism.json) and of names taken from them.

Python's ``json`` module accepts ``NaN``, ``Infinity`` and ``1e400`` (which
becomes infinity), reads integers of any length (or raises a bare
``ValueError`` past 4,300 digits) and recurses once per nesting level. Here:

* ``NaN``/``Infinity`` are refused, and so is any number that is not finite
  as a float or an integer of more than :data:`MAX_INT_DIGITS` digits;
* nesting deeper than :data:`MAX_DEPTH` is refused before parsing (a linear
  scan), so no input can exhaust the stack;
* the file must be a regular file within a size limit (:func:`cadgen_base.files.read_input`).

Every problem is an :class:`~cadgen_base.errors.InputError` subclass naming the
file and, where it can be found, the line.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from cadgen_base.errors import InputError
from cadgen_base.files import read_input

MAX_DEPTH = 64
MAX_INT_DIGITS = 30
NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}"
_NAME = re.compile(NAME_PATTERN)
_STRINGS = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_BRACKETS = re.compile(r"[\[\]{}]")


class _Refused(ValueError):
    def __init__(self, message: str, token: str) -> None:
        super().__init__(message)
        self.message, self.token = message, token


def snippet(text: str, n: int = 24) -> str:
    """A short, quoted, one-line excerpt of untrusted text for an error message."""
    t = text if len(text) <= n else text[:n] + "..."
    return repr(t)


def strict_validator(schema: dict[str, Any]) -> Any:
    """A JSON Schema 2020-12 validator for ``schema`` where "integer" means written whole.

    JSON Schema counts ``60.0`` as an integer; a setting that must be whole is written whole here.
    """
    import jsonschema

    def is_integer(_checker: Any, value: Any) -> bool:
        return isinstance(value, int) and not isinstance(value, bool)

    cls = jsonschema.validators.extend(
        jsonschema.Draft202012Validator,
        type_checker=jsonschema.Draft202012Validator.TYPE_CHECKER.redefine("integer", is_integer))
    return cls(schema)


def field_path(path: Any) -> str:
    """A JSON path as ``a.b[2].c`` for messages."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def check_name(name: Any, *, file: str | Path | None = None, field: str = "name",
               error: type[InputError] = InputError) -> str:
    """A name used as a folder name: 1-64 of ``[A-Za-z0-9_.-]``, starting alphanumeric, matched whole.

    Raises:
        InputError: (or ``error``) Anything else, e.g. ``"../x"``, ``"/abs"`` or ``"walker\\n"``.
    """
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        shown = snippet(name) if isinstance(name, str) else type(name).__name__
        raise error(f"{shown} is not a valid name (1-64 letters, digits, '_', '.', '-', starting with a letter "
                    "or digit)", file=file, field=field)
    return name


def _float(s: str) -> float:
    v = float(s)
    if v in (float("inf"), float("-inf")):
        raise _Refused(f"number {snippet(s)} is out of range", s)
    return v


def _int(s: str) -> int:
    digits = len(s.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise _Refused(f"an integer of {digits} digits is out of range", s)
    return int(s)


def _constant(s: str) -> Any:
    raise _Refused(f"{s} is not a number JSON allows (numbers must be finite)", s)


def _depth(text: str) -> tuple[int, int]:
    """Deepest nesting of ``[`` and ``{`` outside strings, and the offset where it is first reached."""
    bare = _STRINGS.sub('""', text)
    depth = best = 0
    at = 0
    for m in _BRACKETS.finditer(bare):
        if m.group() in "[{":
            depth += 1
            if depth > best:
                best, at = depth, m.start()
                if best > MAX_DEPTH:
                    break
        else:
            depth -= 1
    # Offsets in ``bare`` differ from ``text`` only inside strings; good enough for a line number.
    return best, bare.count("\n", 0, at) + 1


def loads(text: str, *, file: str | Path | None = None, error: type[InputError] = InputError) -> Any:
    """Parse JSON text strictly (finite numbers, bounded integers, bounded depth).

    Raises:
        InputError: (or ``error``) Not JSON, or a refused value; names the line where it can.
    """
    depth, line = _depth(text)
    if depth > MAX_DEPTH:
        raise error(f"nested more than {MAX_DEPTH} levels deep", file=file, line=line)
    try:
        return json.loads(text, parse_float=_float, parse_int=_int, parse_constant=_constant)
    except _Refused as exc:
        pos = text.find(exc.token)
        raise error(exc.message, file=file, line=text.count("\n", 0, pos) + 1 if pos >= 0 else None) from None
    except json.JSONDecodeError as exc:
        raise error(f"not valid JSON: {exc.msg} (column {exc.colno})", file=file, line=exc.lineno) from None
    except (ValueError, RecursionError) as exc:
        raise error(f"not valid JSON ({type(exc).__name__})", file=file) from None


def load_json_file(path: str | Path, limit: int, what: str, error: type[InputError] = InputError) -> tuple[str, Any]:
    """Read and strictly parse a JSON file; returns its text and the document."""
    raw = read_input(path, limit, what, error)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{what} is not UTF-8 text", file=path) from None
    return text, loads(text, file=path, error=error)
