"""Private scratch folders in the system temp folder that a killed process does not leak
for ever: each is named ``<prefix><pid>-<random>``, and making one first removes those of
the same prefix whose process no longer exists (a SIGKILLed bake, a Dask worker killed
mid-job).  A recycled pid only delays a removal; a live process's folder is never touched.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's live process
        return True
    return True


def sweep(prefix: str) -> int:
    """Remove ``<tmp>/<prefix><pid>-*`` folders of processes that are gone; returns how many."""
    pattern = re.compile(re.escape(prefix) + r"(\d+)-[^/]+$")
    n = 0
    for p in Path(tempfile.gettempdir()).glob(f"{prefix}*"):
        m = pattern.match(p.name)
        if m and p.is_dir() and not p.is_symlink() and int(m.group(1)) != os.getpid() \
                and not _alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)
            n += 1
    return n


def make_scratch(prefix: str) -> Path:
    """A new empty scratch folder (removed by the caller; :func:`scratch` does it)."""
    sweep(prefix)
    return Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-"))


@contextmanager
def scratch(prefix: str) -> Iterator[Path]:
    """``with scratch("crackbake-x-") as folder:`` — removed on the way out."""
    folder = make_scratch(prefix)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
