"""Writing files and folders so that nothing half-written is ever left behind: write a
temporary file (or folder) beside the destination, then rename it over the destination
(``os.replace``).  The only temp-then-rename code of the project: the image, glTF, USD
and record writers, and the asset folders of ``crackbake bake`` and ``batch``, use it.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def replace_via_temp(dest, fill: Callable[[str], None], *, keep_suffix: bool = False) -> Path:
    """Call ``fill(tmp_path)`` to write a temporary file beside ``dest``, then rename it
    over ``dest``; the temporary file is removed if anything fails.

    ``keep_suffix``: the temporary name ends in ``dest``'s suffix (writers that choose the
    format by the file name, such as USD's ``Sdf.Layer.Export``, need it).
    """
    dest = Path(dest)
    folder = dest.parent if str(dest.parent) else Path(".")
    suffix = f".tmp{dest.suffix}" if keep_suffix else ".tmp"
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        fill(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a writer should leave
        os.replace(tmp, dest)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return dest


def write_bytes(path, data: bytes) -> Path:
    """Atomically write ``data`` to ``path``."""
    def fill(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)

    return replace_via_temp(path, fill)


def write_text(path, text: str) -> Path:
    """Atomically write UTF-8 ``text`` to ``path``."""
    return write_bytes(path, text.encode("utf-8"))


def copy_file(src, dest) -> Path:
    """Atomically copy ``src`` to ``dest`` (nothing is done when they are the same file)."""
    dest = Path(dest)
    if dest.exists() and os.path.samefile(src, dest):
        return dest
    return replace_via_temp(dest, lambda tmp: shutil.copyfile(src, tmp))


@contextmanager
def folder_via_temp(dest) -> Iterator[Path]:
    """Build a folder in a hidden temporary folder beside ``dest``; rename it to ``dest``
    when the ``with`` block succeeds.

    A previous ``dest`` is first renamed aside (hidden) and removed after the swap, so
    ``dest`` is never partial; on failure — in the block or in the swap itself — the
    temporary folder is removed and ``dest`` is left as it was (renamed back if it was
    already aside).  Hidden names start with ``.<dest name>.`` so a clean-up (the
    batch's, after a killed run) can find them.
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    os.chmod(work, 0o777 & ~_umask())  # mkdtemp's 0700 would stay on the published folder
    old = None
    try:
        yield work
        if dest.exists():
            old = dest.parent / f".{dest.name}.old.{os.getpid()}.{secrets.token_hex(4)}"
            os.replace(dest, old)
        os.replace(work, dest)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        if old is not None and old.exists() and not dest.exists():
            os.replace(old, dest)   # the swap failed half-way: put the previous one back
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
