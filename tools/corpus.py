"""Bake every mesh of a folder the way a new user would and tabulate the outcome.

    python tools/corpus.py [FOLDER] [--preset mud] [--resolution 256] [--timeout 600]

Each mesh runs in its own ``crackbake bake FILE --preset P --resolution R --format glb
--json`` process (a crash or a memory error stays in that process).  One printed line per
mesh, ``name: value`` (the file name in lower case, ``_`` for other characters), with the outcome (``ok`` or the last line of the error), the repairs
the bake reported, the warnings and the wall time; then ``baked: k/n``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SUFFIXES = {".obj", ".ply", ".stl", ".off", ".gltf", ".glb"}


def bake_one(path: Path, preset: str, resolution: int, timeout: float, extra: list[str]
             ) -> dict:
    """Outcome of one CLI bake: ok, seconds, repairs, warnings or error."""
    with tempfile.TemporaryDirectory(prefix="crackbake-corpus-") as out:
        cmd = [sys.executable, "-m", "baker.app.cli", "bake", str(path), "--preset", preset,
               "--resolution", str(resolution), "--format", "glb", "--json", "--quiet",
               "--out", out, *extra]
        t = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, timeout=timeout, check=False)
        except subprocess.TimeoutExpired:
            return {"ok": False, "seconds": timeout, "error": f"timed out after {timeout:g} s"}
        secs = time.perf_counter() - t
        err = proc.stderr.decode(errors="replace").strip().splitlines()
        if proc.returncode != 0:
            return {"ok": False, "seconds": secs, "error": err[-1] if err else
                    f"exit {proc.returncode}"}
        summary = json.loads(proc.stdout.decode().strip().splitlines()[-1])
        return {"ok": True, "seconds": secs, "repairs": summary.get("repairs", {}),
                "warnings": summary.get("warnings", [])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", default=str(Path(__file__).resolve().parents[1].parent
                                                     / "shared" / "meshes"))
    ap.add_argument("--preset", default="mud")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--set", action="append", default=[], help="extra --set overrides")
    args = ap.parse_args(argv)
    files = sorted(p for p in Path(args.folder).iterdir() if p.suffix.lower() in SUFFIXES)
    extra = [x for s in args.set for x in ("--set", s)]
    ok = 0
    for f in files:
        r = bake_one(f, args.preset, args.resolution, args.timeout, extra)
        ok += r["ok"]
        if r["ok"]:
            reps = {k: v for k, v in sorted(r["repairs"].items()) if v}
            rep = ", ".join(f"{k}={v}" for k, v in reps.items()) or "none"
            line = (f"ok; {r['seconds']:.1f} s; repairs: {rep}; warnings: "
                    f"{len(r['warnings'])}" + "".join(f" | {w}" for w in r["warnings"]))
        else:
            line = f"FAILED; {r['seconds']:.1f} s; {r['error']}"
        key = re.sub(r"[^a-z0-9]+", "_", f.name.lower()).strip("_")
        print(f"{key}: {line}", flush=True)
    print(f"baked: {ok}/{len(files)}")
    return 0 if ok == len(files) else 1


if __name__ == "__main__":
    sys.exit(main())
