"""Time-lapse frames of the cracking (Iben & O'Brien 2009, Fig. 14) from the crack record.

Every crack edge keeps the event that created it (edges split later keep their birth), so
the crack network as it stood after event ``k`` is exactly the set of edges with
``crack_event ≤ k``: frames need no re-run and no snapshots during the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import SimResult


@dataclass(frozen=True)
class Frame:
    """The crack network after ``event`` (simulated ``time``): ``edges`` (E,) bool mask of
    the result's crack edges that existed then."""

    index: int
    event: int
    time: float
    edges: np.ndarray


def frames(result: SimResult, n: int, by: str = "time") -> list[Frame]:
    """``n`` frames evenly spaced in simulated time (``by="time"``) or in events.

    The last frame is always the final state.  Raises ValueError for ``n < 1`` or an
    unknown ``by``.
    """
    if n < 1:
        raise ValueError(f"frames: expected n ≥ 1, got {n}")
    if by not in ("time", "events"):
        raise ValueError(f"frames: expected by='time' or 'events', got {by!r}")
    ev, tm = result.crack_event, result.crack_time
    if ev.size == 0:
        return [Frame(i, 0, 0.0, np.zeros(0, bool)) for i in range(n)]
    out = []
    if by == "events":
        cuts = np.linspace(0, int(ev.max()), n + 1)[1:]
        for i, c in enumerate(cuts):
            mask = ev <= c
            out.append(Frame(i, int(c), float(tm[mask].max()) if mask.any() else 0.0, mask))
    else:
        cuts = np.linspace(0.0, float(tm.max()), n + 1)[1:]
        for i, c in enumerate(cuts):
            mask = tm <= c
            out.append(Frame(i, int(ev[mask].max()) if mask.any() else 0, float(c), mask))
    return out
