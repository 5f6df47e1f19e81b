"""Reading the user's input files safely: regular files only, with a size limit.

Every file cadgen reads on the user's behalf (a BVH clip, a design, a
mechanism, a catalogue table) comes through :func:`read_input`:

* devices, FIFOs, sockets and folders are refused, and so is anything under
  ``/proc``, ``/sys`` or ``/dev`` (their "files" report size 0 and can hold
  secrets such as a process's environment);
* the file is opened non-blocking, so a FIFO never hangs the program, and
  checked with ``fstat`` on the open descriptor (no race with a swap);
* at most ``limit`` bytes are read; a larger file is refused with its size.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cadgen_base.errors import InputError

_PSEUDO = ("/proc", "/sys", "/dev")


def _fmt_size(n: int) -> str:
    return f"{n / 2**20:.1f} MB" if n >= 2**20 else f"{n / 2**10:.0f} KB" if n >= 2**10 else f"{n} bytes"


def read_input(path: str | Path, limit: int, what: str, error: type[InputError] = InputError) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Args:
        path: The file.
        limit: Largest size accepted, bytes.
        what: What the file is, for messages ("clip", "design file").
        error: The exception class raised (it names the file).

    Raises:
        InputError: (or ``error``) The path is not a regular file, is too large or cannot be read.
    """
    p = Path(path)
    text = str(p)
    if "\x00" in text:
        raise error(f"the {what}'s path contains a NUL byte", file=text.replace("\x00", "\\0"))
    try:
        real = os.path.realpath(p)
    except (OSError, ValueError):
        real = text
    if any(real == d or real.startswith(d + "/") for d in _PSEUDO):
        raise error(f"{what} is a system pseudo-file ({real}), not a file of yours", file=p)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise error(f"cannot read the {what}: no such file", file=p) from None
    except IsADirectoryError:
        raise error(f"{what} is a folder, not a file", file=p) from None
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror or exc})", file=p) from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise error(f"{what} is a folder, not a file", file=p)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                    or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a file")
            raise error(f"{what} is {kind}, not a regular file", file=p)
        if st.st_size > limit:
            raise error(f"{what} is {_fmt_size(st.st_size)}; the limit is {_fmt_size(limit)}", file=p)
        chunks = []
        got = 0
        while True:
            b = os.read(fd, min(1 << 22, limit + 1 - got))
            if not b:
                break
            chunks.append(b)
            got += len(b)
            if got > limit:
                raise error(f"{what} is larger than the limit of {_fmt_size(limit)}", file=p)
        return b"".join(chunks)
    except OSError as exc:
        raise error(f"cannot read the {what} ({exc.strerror or exc})", file=p) from None
    finally:
        os.close(fd)
