"""``crackbake`` — the command line, a thin layer over :mod:`baker.bake`, :mod:`baker.export`
and :mod:`baker.presets`.

    crackbake bake [INPUT] --preset NAME --out DIR [--set key=value …] [--seed N]
                   [--resolution N] [--format glb,usdz,…] [--profile P] [--keep-uvs]
                   [--faces N] [--frames N] [--json] [--quiet] [--debug]
    crackbake batch MANIFEST.toml [--jobs N] [--out DIR] [--json]
    crackbake preview FILE [-o preview.png] [--size N] [--views N]
    crackbake presets [NAME]
    crackbake validate FILE …

Exit codes: 0 success, 1 an asset failed, 2 a usage or preset error.  Errors are one line
(what, where, what was expected) unless ``--debug``.  Each asset is written into a
temporary folder beside its destination and renamed into place when complete, so a
failure never leaves a partial output.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """A problem with the command line or a preset (exit code 2)."""


def _log(args, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(msg, file=sys.stderr, flush=True)


def _formats(text: str) -> list[str]:
    from .export import FORMATS

    out = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise UsageError(f"--format: expected a comma-separated list of {', '.join(FORMATS)}, "
                         f"got {text!r}")
    return out


def _preset(args):
    from . import presets

    overrides = list(args.set or [])
    if args.resolution is not None:
        overrides.append(f"bake.resolution={args.resolution}")
    if args.faces is not None:
        overrides.append(f"bake.output_faces={args.faces}")
    if args.keep_uvs:
        overrides.append("bake.keep_uvs=true")
    if args.profile is not None:
        overrides.append(f"bake.normal_convention=\"{_profile_convention(args.profile)}\"")
    try:
        return presets.apply_overrides(args.preset, overrides)
    except presets.PresetError as e:
        raise UsageError(str(e)) from e


def _profile_convention(name: str) -> str:
    from .profiles import get_profile

    try:
        return get_profile(name).normal_convention
    except ValueError as e:
        raise UsageError(f"--profile: {e}") from e


class Progress:
    """Progress for one bake: a tqdm bar on a terminal (stage, crack events and the
    largest separation value v⁺ of the last event — the stress still to relieve), plain
    log lines otherwise, nothing with ``--quiet``."""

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


def cmd_bake(args) -> int:
    from .batch import bake_to_dest
    from .pipeline.load import load_mesh

    formats = _formats(args.format)
    preset = _preset(args)
    t0 = time.perf_counter()
    mesh = load_mesh(args.input) if args.input else None  # InputError: the asset failed
    name = mesh.name if mesh is not None else None
    from .presets import build_asset

    mesh = mesh if mesh is not None else build_asset(preset)
    dest = Path(args.out) / mesh.name
    _log(args, f"crackbake: baking {mesh.name} with preset {preset.name} (seed {args.seed})")
    prog = Progress(mesh.name, args.quiet)
    try:
        done = bake_to_dest(mesh, preset, formats, args.profile or "khronos", args.seed, dest,
                            name=name, frames=args.frames, progress=prog)
    finally:
        prog.close()
    summary = {"asset": done["name"], "preset": preset.name, "seed": args.seed,
               "out": str(dest), "assets": {k: str(dest / v) for k, v in done["assets"].items()},
               "manifest": str(dest / done["manifest"]),
               "cracks": str(dest / f"{done['name']}_cracks.json"),
               "frames": [str(dest / f) for f in done["frames"]],
               "crack_events": done["crack_events"], "crack_edges": done["crack_edges"],
               "warnings": done["warnings"], "seconds": round(time.perf_counter() - t0, 3),
               "timings": done["timings"]}
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        _log(args, f"crackbake: {done['crack_events']} crack events, {done['crack_edges']} "
                   f"crack edges; wrote {dest} in {summary['seconds']:.1f} s")
    for w in done["warnings"]:
        _log(args, f"crackbake: warning: {w}")
    return EXIT_OK


def cmd_preview(args) -> int:
    from .app.preview import PreviewError, render_preview

    try:
        out = render_preview(args.file, args.output, size=args.size, views=args.views)
    except PreviewError as e:
        raise _Failed(str(e)) from e
    _log(args, f"crackbake: wrote {out}")
    return EXIT_OK


class _Failed(Exception):
    """The command failed on its input (exit code 1)."""


def cmd_batch(args) -> int:
    from .batch import ManifestError, run_batch

    if args.jobs < 1:
        raise UsageError(f"--jobs: expected ≥ 1, got {args.jobs}")
    try:
        rep = run_batch(args.manifest, jobs=args.jobs, quiet=args.quiet, out=args.out)
    except ManifestError as e:
        raise UsageError(str(e)) from e
    line = (f"crackbake: batch: {rep.baked} baked, {rep.skipped} skipped, {rep.failed} failed; "
            f"report {rep.report_path}")
    if args.json:
        print(json.dumps({"baked": rep.baked, "skipped": rep.skipped, "failed": rep.failed,
                          "report": str(rep.report_path)}, sort_keys=True))
    else:
        _log(args, line)
    return EXIT_FAILED if rep.failed else EXIT_OK


def cmd_presets(args) -> int:
    from . import presets

    if args.name:
        try:
            print(presets.to_toml(presets.load_preset(args.name)), end="")
        except presets.PresetError as e:
            raise UsageError(str(e)) from e
        return EXIT_OK
    for name, desc in presets.list_presets():
        print(f"{name:20s} {desc}")
    return EXIT_OK


def cmd_validate(args) -> int:
    if args.install:
        from .formats.gltf_validate import install_validator

        print(f"crackbake: glTF validator installed in {install_validator()}")
    elif not args.files:
        raise UsageError("validate: expected FILE … or --install")
    failed = 0
    for f in args.files:
        p = Path(f)
        suffix = p.suffix.lower()
        if not p.exists():
            print(f"{p}: no such file", file=sys.stderr)
            failed += 1
            continue
        if suffix in (".glb", ".gltf"):
            from .formats.gltf_validate import validate_gltf

            rep = validate_gltf(p)
            ok = rep.errors == 0
            line = f"{p}: glTF {rep.errors} errors, {rep.warnings} warnings"
        elif suffix in (".usda", ".usdc", ".usd", ".usdz"):
            from .formats.usd_validate import validate_usd

            rep = validate_usd(p)
            ok = not rep.errors
            line = f"{p}: USD {len(rep.errors)} errors, {len(rep.warnings)} warnings"
            for e in rep.errors:
                line += f"\n  error: {e}"
        else:
            print(f"{p}: expected a .glb, .gltf, .usda, .usdc or .usdz file", file=sys.stderr)
            failed += 1
            continue
        print(line)
        failed += 0 if ok else 1
    return EXIT_FAILED if failed else EXIT_OK


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="crackbake", description="Procedural crack maps and "
                                 "assets (Iben & O'Brien 2009).")
    ap.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("bake", help="bake one asset (the preset's built-in asset by default)")
    b.add_argument("input", nargs="?", help="mesh file (OBJ, PLY, STL, OFF, glTF/GLB)")
    b.add_argument("--preset", default="mud", help="preset name or .toml path (default mud)")
    b.add_argument("--out", default="crackbake-out", help="output folder")
    b.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a preset value (dotted key), repeatable")
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--resolution", type=int)
    b.add_argument("--format", default="glb", help="glb,gltf,usda,usdc,usdz (default glb)")
    b.add_argument("--profile", help="khronos (default), unreal, unity or godot")
    b.add_argument("--keep-uvs", action="store_true", help="keep the input mesh and its UVs")
    b.add_argument("--faces", type=int, help="simplification target of the output mesh")
    b.add_argument("--frames", type=int, default=0, help="write N time-lapse frames")
    b.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    b.add_argument("--quiet", action="store_true", help="no progress lines")
    b.add_argument("--debug", action="store_true", help="show tracebacks")
    b.set_defaults(func=cmd_bake)
    p = sub.add_parser("presets", help="list presets, or print one fully resolved")
    p.add_argument("name", nargs="?")
    p.set_defaults(func=cmd_presets)
    m = sub.add_parser("batch", help="bake many assets × presets from a manifest (resumable)")
    m.add_argument("manifest", help="batch manifest (TOML)")
    m.add_argument("--jobs", type=int, default=1, help="parallel jobs (processes)")
    m.add_argument("--out", help="output tree (default: the manifest's `out`)")
    m.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    m.add_argument("--quiet", action="store_true")
    m.add_argument("--debug", action="store_true", help="show tracebacks")
    m.set_defaults(func=cmd_batch)
    pv = sub.add_parser("preview", help="render a baked asset (glb, gltf, usd) from a few views")
    pv.add_argument("file")
    pv.add_argument("-o", "--output", default="preview.png")
    pv.add_argument("--size", type=int, default=512, help="height of each view in pixels")
    pv.add_argument("--views", type=int, default=4)
    pv.add_argument("--quiet", action="store_true")
    pv.add_argument("--debug", action="store_true", help="show tracebacks")
    pv.set_defaults(func=cmd_preview)
    v = sub.add_parser("validate", help="run the glTF and USD validators")
    v.add_argument("files", nargs="*")
    v.add_argument("--install", action="store_true",
                   help="install the pinned Khronos glTF validator into the user cache (npm)")
    v.set_defaults(func=cmd_validate)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # argparse: usage errors exit 2 already
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    debug = getattr(args, "debug", False)
    try:
        return args.func(args)
    except UsageError as e:
        print(f"crackbake: {e}", file=sys.stderr)
        if debug:
            traceback.print_exc()
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # an asset failed: one line, traceback only with --debug
        print(f"crackbake: {args.command} failed: {e}", file=sys.stderr)
        if debug:
            traceback.print_exc()
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
