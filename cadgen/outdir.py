"""Output folders that never lose a user's data.

Rules (all checked before any work starts):

* ``--out`` is written only if it is absent, empty, or a previous cadgen output,
  recognised by the marker file :data:`MARKER` that cadgen writes into every
  output folder it makes (or, for folders written before the marker existed,
  by holding nothing but the files cadgen writes). Anything else is refused
  with a clear error, so a folder holding a user's files is never replaced.
* ``/``, the current folder, the home folder and every ancestor of the current
  folder are refused whatever they hold; so is a symlink (replacing it would
  replace what it points at in the user's eyes) and anything that is not a folder.
* The parent must be writable: the staging folder is created up front, so a
  read-only destination fails in milliseconds, not after the build.

A build writes into a staging folder beside the target
(``.<name>.cadgen-tmp-<pid>-<random>``) and swaps it in with one atomic
``renameat2(RENAME_EXCHANGE)`` (Linux), so after a kill at any moment the
target is either the complete old output or the complete new one. Where the
exchange is not available, the swap is two renames, and the next run restores
the old folder if a kill fell between them. Staging and old folders of runs
whose process is gone are removed by the next run into the same parent (only
those with the marker inside, so nothing cadgen did not make).
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import re
import secrets
import shutil
import tempfile
from pathlib import Path

from cadgen_base.errors import InputError

MARKER = ".cadgen-output"
_STAGING = re.compile(r"\A\.(?P<name>.+)\.cadgen-(?P<kind>tmp|old)-(?P<pid>\d+)-[0-9a-f]{8}\Z")
_NAME_MAX = 255


def _marker_text(kind: str) -> str:
    from cadgen import __version__

    return json.dumps({"cadgen": __version__, "kind": kind}) + "\n"


# What cadgen 0.1 wrote before the marker existed: a folder holding only these is taken as its output.
_LEGACY_FILES = {"assembly.step", "assembly.png", "assembly.glb", "viewer.html", "bom.csv", "mechanism.json",
                 "preview.gif", "report.md", "collision.json", "collision.md", "collision.png"}
_LEGACY_DIRS = {"parts": (".dxf",), "sheets": (".dxf", ".png"), "fidelity": (".png",)}


def _legacy_output(folder: Path) -> bool:
    """A folder written by cadgen before the marker: nothing in it but the files cadgen writes."""
    for e in folder.iterdir():
        if e.is_symlink():
            return False
        if e.is_file() and e.name in _LEGACY_FILES:
            continue
        if e.is_dir() and e.name in _LEGACY_DIRS:
            if all(f.is_file() and not f.is_symlink() and f.suffix in _LEGACY_DIRS[e.name] for f in e.iterdir()):
                continue
        return False
    return True


def is_cadgen_output(folder: Path) -> bool:
    """True if ``folder`` is a real folder carrying cadgen's marker file (or an output of cadgen 0.1, before it)."""
    try:
        if folder.is_symlink() or not folder.is_dir():
            return False
        marker = folder / MARKER
        if marker.is_file() and not marker.is_symlink():
            return True
        return any(folder.iterdir()) and _legacy_output(folder)
    except (OSError, ValueError):
        return False


def check_path_text(path: Path, what: str) -> None:
    """Refuse paths the OS cannot take (NUL bytes, over-long names) with a clear error."""
    text = str(path)
    if "\x00" in text:
        raise InputError(f"{what}: the path contains a NUL byte")
    if len(os.fsencode(text)) > 4000:
        raise InputError(f"{what}: the path is {len(text)} characters long (at most 4000)")
    for part in Path(text).parts:
        if len(os.fsencode(part)) > _NAME_MAX:
            raise InputError(f"{what}: a path component is {len(os.fsencode(part))} bytes long "
                             f"(at most {_NAME_MAX}): {part[:24]!r}...")


def _forbidden(target: Path) -> str | None:
    """Why ``target`` (absolute, normalised) may never be an output folder, or None."""
    if target == Path(target.anchor):
        return "it is the file system's root"
    cwd = Path.cwd().resolve()
    try:
        home: Path | None = Path.home().resolve()
    except (RuntimeError, KeyError, OSError):
        home = None
    resolved = target.resolve()
    if resolved == cwd:
        return "it is the current folder"
    if resolved in cwd.parents:
        return "it holds the current folder"
    if home is not None and (resolved == home or resolved in home.parents):
        return "it is the home folder" if resolved == home else "it holds the home folder"
    return None


def check_target(out_dir: Path, what: str = "--out") -> Path:
    """Check that ``out_dir`` may be (re)written by cadgen; return it absolute.

    Raises:
        InputError: The folder holds files cadgen did not make, is a protected
            folder, a symlink or a file, or its parent cannot be written.
    """
    check_path_text(out_dir, what)
    target = Path(os.path.abspath(out_dir))
    why = _forbidden(target)
    if why:
        raise InputError(f"{what} {out_dir}: refused, {why}; choose a new or empty folder")
    try:
        if target.is_symlink():
            raise InputError(f"{what} {out_dir}: is a symlink; give the folder itself (or a new one)")
        if target.exists():
            if not target.is_dir():
                raise InputError(f"{what} {out_dir}: exists and is not a folder")
            if any(target.iterdir()) and not is_cadgen_output(target):
                raise InputError(f"{what} {out_dir}: the folder holds files cadgen did not make (no {MARKER} "
                                 "marker); cadgen replaces only its own output folders: choose a new or empty "
                                 "folder")
        parent = target.parent
        for anc in [parent, *parent.parents]:  # the nearest folder that exists is where the first write goes
            if anc.exists():
                if not anc.is_dir():
                    raise InputError(f"{what} {out_dir}: {anc} is not a folder")
                if not os.access(anc, os.W_OK | os.X_OK):
                    raise InputError(f"{what} {out_dir}: cannot write in {anc} (permission denied)")
                break
    except PermissionError:
        raise InputError(f"{what} {out_dir}: permission denied") from None
    except OSError as exc:
        raise InputError(f"{what} {out_dir}: {exc.strerror or exc}") from None
    return target


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(target: Path) -> list[str]:
    """Tidy after killed runs into ``target``'s parent; returns what was done (for tests and progress).

    * ``target`` missing and an old copy left by a kill between the two renames of the fallback
      swap: the old copy is put back.
    * Staging and old folders of ``target`` whose process is gone: removed (only with the marker inside).
    """
    done: list[str] = []
    parent = target.parent
    try:
        entries = list(parent.iterdir())
    except OSError:
        return done
    for e in sorted(entries):
        m = _STAGING.match(e.name)
        if not m or m["name"] != target.name or _alive(int(m["pid"])) or not is_cadgen_output(e):
            continue
        if m["kind"] == "old" and not target.exists():
            try:
                os.rename(e, target)
                done.append(f"restored {target.name} from {e.name}")
                continue
            except OSError:
                pass
        shutil.rmtree(e, ignore_errors=True)
        done.append(f"removed {e.name}")
    return done


class Staging:
    """A staging folder beside ``target``, made exclusively and marked; :meth:`commit` swaps it in.

    Use as a context manager: leaving the block without :meth:`commit` removes the staging folder.
    """

    def __init__(self, target: Path, kind: str = "build output") -> None:
        self.target = Path(target)
        self.kind = kind
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            recover(self.target)
            while True:
                path = parent / f".{self.target.name}.cadgen-tmp-{os.getpid()}-{secrets.token_hex(4)}"
                try:
                    os.mkdir(path, 0o755)  # fails if anything exists there: never through an existing path
                    break
                except FileExistsError:
                    continue
        except PermissionError:
            raise InputError(f"cannot write in {parent} (permission denied)") from None
        except OSError as exc:
            raise InputError(f"cannot create the output folder in {parent}: {exc.strerror or exc}") from None
        self.path = path
        write_new(path / MARKER, _marker_text(kind))
        self._done = False

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._done:
            shutil.rmtree(self.path, ignore_errors=True)

    def commit(self) -> Path:
        """Swap the staging folder in for the target; the old output (if any) is removed afterwards."""
        target = self.target
        if target.is_symlink() or (target.exists() and any(target.iterdir()) and not is_cadgen_output(target)):
            # Something appeared there during the build: never replace it; keep the new output where it is.
            self._done = True
            raise InputError(f"{target} changed during the build and holds files cadgen did not make; "
                             f"the new output is left in {self.path}")
        if not target.exists():
            os.rename(self.path, target)
        elif _exchange(self.path, target):
            shutil.rmtree(self.path, ignore_errors=True)  # now holds the old output
        else:
            old = target.with_name(f".{target.name}.cadgen-old-{os.getpid()}-{secrets.token_hex(4)}")
            os.rename(target, old)  # a kill here is repaired by recover() at the next run
            os.rename(self.path, target)
            shutil.rmtree(old, ignore_errors=True)
        self._done = True
        return target


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two folders (Linux renameat2); False where the system cannot."""
    if os.environ.get("CADGEN_NO_EXCHANGE"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.EXDEV):
        return False
    raise OSError(err, os.strerror(err), str(b))


def write_new(path: Path, data: str | bytes) -> None:
    """Write a file that must not exist yet (``O_EXCL``: never through an existing path or symlink)."""
    raw = data.encode() if isinstance(data, str) else data
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(raw)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Replace ``path`` with ``data`` atomically: a fresh temporary file (``mkstemp``) beside it, then rename.

    A symlink at ``path`` is replaced by the file, never written through.
    """
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def prepare_folder(target: Path, kind: str) -> Path:
    """Make sure ``target`` exists as a cadgen output folder (marker written if new); for single-file writers."""
    target = check_target(target)
    try:
        target.mkdir(parents=True, exist_ok=True)  # another cadgen run may make it at the same moment
        if not (target / MARKER).exists():
            try:
                write_new(target / MARKER, _marker_text(kind))
            except FileExistsError:
                pass
    except PermissionError:
        raise InputError(f"cannot write in {target} (permission denied)") from None
    except OSError as exc:
        raise InputError(f"cannot create {target}: {exc.strerror or exc}") from None
    return target
