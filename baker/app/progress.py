"""Progress of a bake on the terminal: a tqdm bar on a terminal (stages, crack events and
the largest separation value v⁺ of the last event — the stress still to relieve), plain
stage lines otherwise, nothing when quiet.  Used as the ``progress`` hook of
:func:`baker.app.api.bake_asset`; the hook protocol is :func:`baker.pipeline.bake.bake`'s.
"""

from __future__ import annotations

import sys


class Progress:
    """Progress for one bake called ``name`` (see the module notes); ``quiet`` silences it.
    Call :meth:`close` when the bake ends."""

    LOG_EVERY = 500  #: events between plain log lines

    def __init__(self, name: str, quiet: bool):
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.name = name
        self.bar = None
        self.events = 0

    def __call__(self, stage: str, info: dict) -> None:
        if self.quiet:
            return
        if stage == "event":
            ev = info["event"]
            self.events += 1
            if self.bar is not None:
                self.bar.update(1)
                if self.events % 20 == 0:
                    self.bar.set_postfix_str(f"v+ {ev.value:.3f}")
            elif self.events % self.LOG_EVERY == 0:
                print(f"crackbake: {self.name}: {self.events} crack events "
                      f"(v+ {ev.value:.3f})", file=sys.stderr, flush=True)
            return
        if self.tty:
            if stage == "simulate":
                from tqdm import tqdm

                self.bar = tqdm(desc=f"{self.name}: simulate", unit=" events", file=sys.stderr,
                                leave=False)
            else:
                self.close()
                print(f"crackbake: {self.name}: {stage}", file=sys.stderr, flush=True)
        else:
            print(f"crackbake: {self.name}: {stage}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
