"""Writing files so that nothing half-written is ever left behind: write a temporary file
beside the destination, then rename it over the destination (``os.replace``)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def replace_via_temp(dest: Path, fill) -> None:
    """Call ``fill(tmp_path)`` to write a temporary file beside ``dest``, then rename it
    over ``dest``; the temporary file is removed if anything fails."""
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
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


def write_bytes(path, data: bytes) -> Path:
    """Atomically write ``data`` to ``path``."""
    path = Path(path)

    def fill(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)

    replace_via_temp(path, fill)
    return path


def write_text(path, text: str) -> Path:
    """Atomically write UTF-8 ``text`` to ``path``."""
    return write_bytes(path, text.encode("utf-8"))


def copy_file(src, dest) -> Path:
    """Atomically copy ``src`` to ``dest``."""
    dest = Path(dest)
    replace_via_temp(dest, lambda tmp: shutil.copyfile(src, tmp))
    return dest
