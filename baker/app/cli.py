"""``crackbake`` — the command line, a thin layer over the Python API
(:mod:`baker.app.api`), batches (:mod:`baker.app.batch`), the preview and the presets.

    crackbake bake [INPUT] --preset NAME --out DIR [--quality TIER] [--set key=value …] [--seed N]
                   [--resolution N] [--format glb,usdz,…] [--profile P] [--keep-uvs] [--preset-colors]
                   [--faces N] [--meters-per-unit M] [--frames N] [--tile] [--report] [--json]
                   [--quiet] [--debug]
    crackbake batch MANIFEST.toml [--jobs N | --cluster local:N | --scheduler tcp://HOST:PORT]
                    [--shared-fs] [--no-report] [--out DIR] [--json]
    crackbake preview FILE [-o preview.png] [--size N] [--views N]
    crackbake presets [NAME]
    crackbake validate FILE … | --install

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


class _Failed(Exception):
    """The command failed on its input (exit code 1)."""


def _log(args, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(msg, file=sys.stderr, flush=True)


def _usage(fn, *a, what: str = ""):
    """``fn(*a)``, a ValueError turned into a UsageError (prefixed with ``what``)."""
    try:
        return fn(*a)
    except ValueError as e:
        raise UsageError(f"{what}{e}") from e


def _formats(text: str) -> list[str]:
    from baker.formats.write import check_formats

    names = [f.strip().lower() for f in text.split(",") if f.strip()]
    return _usage(check_formats, names, what="--format: ")


def _preset(args):
    from .presets import apply_overrides

    overrides = list(args.set or [])
    if args.quality is not None:
        overrides.insert(0, f"quality={args.quality}")
    if args.resolution is not None:
        overrides.append(f"{'tile' if getattr(args, 'tile', False) else 'bake'}.resolution="
                         f"{args.resolution}")
    if args.faces is not None:
        overrides.append(f"bake.output_faces={args.faces}")
    if args.keep_uvs:
        overrides.append("bake.keep_uvs=true")
    if args.preset_colors:
        overrides.append("bake.preset_colors=true")
    return _usage(apply_overrides, args.preset, overrides)


def cmd_bake(args) -> int:
    from baker.package.profiles import get_profile
    from baker.pipeline.load import load_mesh

    from .api import bake_asset, input_record, write_asset
    from .builtin_assets import build_asset
    from .progress import Progress

    from .api import TileError

    # a tileable material ships its glTF sample and its USD material by default
    formats = _formats(args.format or ("glb,usda" if args.tile else "glb"))
    profile = _usage(get_profile, args.profile or "khronos", what="--profile: ").name
    if args.tile and args.input:
        raise UsageError(f"--tile makes a tileable material on its own domain: it takes no "
                         f"input mesh (got {args.input})")
    preset = _preset(args)
    mpu = args.meters_per_unit
    if mpu is not None and not (mpu > 0 and mpu < float("inf")):
        raise UsageError(f"--meters-per-unit: expected a finite value > 0, got {mpu!r}")
    t0 = time.perf_counter()
    if args.tile:
        why = preset.tile_refusal()
        if why:
            raise UsageError(why)
        mesh = None
        asset_name = preset.asset_name
    else:
        mesh = load_mesh(args.input) if args.input else build_asset(preset.asset,
                                                                    preset.asset_name)
        asset_name = mesh.name
    dest = Path(args.out) / asset_name
    what = "tileable material" if args.tile else ""
    _log(args, f"crackbake: baking {what + ' ' if what else ''}{asset_name} with preset "
               f"{preset.name} (seed {args.seed})")
    prog = Progress(asset_name, args.quiet)
    try:
        try:
            baked = bake_asset(mesh, preset, seed=args.seed, progress=prog, tile=args.tile,
                               meters_per_unit=args.meters_per_unit)
        except TileError as e:
            raise UsageError(str(e)) from e
        prog("write", {})
        written = write_asset(baked, dest, formats=formats, profile=profile, frames=args.frames)
    finally:
        prog.close()
    res = baked.result
    summary = {"asset": baked.name, "preset": preset.name, "quality": preset.quality,
               "tile": None if res.period is None else list(res.period),
               "seed": args.seed, "sim_triangles": int(res.sim.faces.shape[0]),
               "out": str(written.folder),
               "assets": {k: str(v) for k, v in written.assets.items()},
               "manifest": str(written.manifest), "cracks": str(written.files.cracks),
               "frames": [str(written.folder / t.file) for t in written.package.frames],
               "crack_events": int(res.sim.n_events),
               "crack_edges": int(res.sim.crack_roots.shape[0]),
               **input_record(res), "seconds": round(time.perf_counter() - t0, 3),
               "timings": {k: round(v, 4) for k, v in res.timings.items()}}
    if args.report:
        from .report_html import write_bake_report

        summary["report"] = str(write_bake_report(baked, written, Path(args.out),
                                                  seconds=summary["seconds"]))
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        _log(args, f"crackbake: {summary['crack_events']} crack events, "
                   f"{summary['crack_edges']} crack edges; wrote {dest} in "
                   f"{summary['seconds']:.1f} s")
    for w in res.warnings:
        _log(args, f"crackbake: warning: {w}")
    return EXIT_OK


def cmd_preview(args) -> int:
    from .preview import PreviewError, render_preview

    try:
        out = render_preview(args.file, args.output, size=args.size, views=args.views)
    except PreviewError as e:
        raise _Failed(str(e)) from e
    _log(args, f"crackbake: wrote {out}")
    return EXIT_OK


def cmd_batch(args) -> int:
    from .batch import ManifestError, run_batch
    from .batch_exec import parse_cluster

    if args.jobs < 1:
        raise UsageError(f"--jobs: expected ≥ 1, got {args.jobs}")
    if args.scheduler and args.cluster:
        raise UsageError("--scheduler and --cluster: expected one of them, not both")
    try:
        local = parse_cluster(args.cluster) if args.cluster else None
        rep = run_batch(args.manifest, jobs=args.jobs, quiet=args.quiet, out=args.out,
                        scheduler=args.scheduler, cluster=local, shared_fs=args.shared_fs,
                        report=not args.no_report)
    except ManifestError as e:
        raise UsageError(str(e)) from e
    if args.json:   # run_batch itself logs the summary line (unless quiet)
        print(json.dumps({"baked": rep.baked, "skipped": rep.skipped, "failed": rep.failed,
                          "report": str(rep.report_path)}, sort_keys=True))
    return EXIT_FAILED if rep.failed else EXIT_OK


def cmd_presets(args) -> int:
    from . import presets

    if args.name:
        print(presets.to_toml(_usage(presets.load_preset, args.name)), end="")
        return EXIT_OK
    for name, desc in presets.list_presets():
        print(f"{name:20s} {desc}")
    return EXIT_OK


def cmd_validate(args) -> int:
    if args.install:
        from baker.formats.gltf_validate import install_validator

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
            from baker.formats.gltf_validate import validate_gltf

            rep = validate_gltf(p)
            ok = rep.errors == 0
            line = f"{p}: glTF {rep.errors} errors, {rep.warnings} warnings"
            for m in rep.messages:
                if m.severity in ("error", "warning"):
                    line += f"\n  {m}"
        elif suffix in (".usda", ".usdc", ".usd", ".usdz"):
            from baker.formats.usd_validate import validate_usd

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
    b.add_argument("--quality", help="the preset's quality tier: draft (fast previews) or "
                   "paper (the paper's triangle count); default: the preset's own values")
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--resolution", type=int)
    b.add_argument("--format", help="glb,gltf,usda,usdc,usdz (default glb; glb,usda with --tile)")
    b.add_argument("--profile", help="khronos (default), unreal, unity or godot")
    b.add_argument("--keep-uvs", action="store_true", help="keep the input mesh and its UVs")
    b.add_argument("--preset-colors", action="store_true",
                   help="the preset's colours instead of the input's own material")
    b.add_argument("--faces", type=int, help="simplification target of the output mesh")
    b.add_argument("--meters-per-unit", type=float, metavar="M",
                   help="the input's unit in metres (glTF says 1; other formats do not)")
    b.add_argument("--frames", type=int, default=0, help="write N time-lapse frames")
    b.add_argument("--tile", action="store_true", help="bake a tileable material (the preset's "
                   "[tile]: size, aspect, resolution, triangles) instead of an asset; no INPUT")
    b.add_argument("--report", action="store_true",
                   help="also write DIR/<asset>_report.html (preview, maps, statistics)")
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
    m.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the jobs on this Dask scheduler's workers (crackbake[dask])")
    m.add_argument("--cluster", metavar="local:N",
                   help="start a Dask LocalCluster of N worker processes (crackbake[dask])")
    m.add_argument("--shared-fs", action="store_true",
                   help="workers write the asset folders themselves (they see --out at the "
                   "same path); default: they send the files back")
    m.add_argument("--no-report", action="store_true",
                   help="no previews or thumbnails for batch_report.html")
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
