"""The xatlas child process of :func:`baker.pipeline.unwrap.unwrap`:
``python -m baker.pipeline.xatlas_child IN.npz OUT.npz``.

xatlas has crashed (segfault) and taken minutes on some meshes, so it never runs in the
caller's process (see :mod:`baker.pipeline.unwrap`, which also documents the atlas
conventions).  Here: one atlas search — xatlas's charts, packed at the largest texel
density that fits one resolution² page — with the faces xatlas leaves out of every chart
charted apart as proxies.
"""

from __future__ import annotations

import sys

import numpy as np

from baker.formats.atomic import replace_via_temp

PACK_ATTEMPTS = 8  #: xatlas packs tried while searching the texel density
PACK_SHRINK = 0.98  #: safety factor on the density that makes the atlas fit
PACK_FILL = 0.9  #: stop searching the density once the atlas side is ≥ this × resolution
SHRINK_ATTEMPTS = 12  #: further packs, halving the density, when none of those fit


_EXIT_REPORTED = 3  #: child exit status for an error it caught and reported on stderr
_EXIT_NO_FIT = 4  #: child exit status: the charts did not fit one atlas (reported on stderr)


class _PackFailed(RuntimeError):
    """The child could not pack the charts into one atlas."""


NO_CHART = 0xFFFFFFFF  #: xatlas's chart index of a vertex in no chart (a face it ignored)


def xatlas_pack(positions: np.ndarray, faces: np.ndarray, resolution: int, padding: int,
                chart: dict | None = None, lone: np.ndarray | None = None) -> dict:
    """Run xatlas in this process (the child's work; call :func:`unwrap` instead).

    ``chart`` overrides xatlas ChartOptions fields (e.g. ``{"max_iterations": 4}``).
    ``positions`` should be normalised (``unwrap`` passes them centred, unit size):
    xatlas's epsilons are absolute.

    Faces xatlas leaves out of every chart (chart index :data:`NO_CHART`: slivers below
    its area epsilon) are charted apart, each as an equilateral proxy triangle of its own
    longest edge (at least 1% of the mesh size), packed into the same atlas, so every face
    gets texels.

    Returns a dict of ``vmapping`` (K,), ``faces`` (M, 3), ``texel`` (K, 2) texel
    coordinates in the resolution² atlas, ``vertex_chart`` (K,), ``utilization``,
    ``texels_per_unit`` (texels per unit of ``positions``), ``proxy_faces``.
    """
    import xatlas

    p32 = np.ascontiguousarray(positions, dtype=np.float32)
    fcs = np.ascontiguousarray(faces, dtype=np.int64)
    # faces charted apart as proxies: those asked for, and those xatlas leaves out
    lone = np.zeros(fcs.shape[0], bool) if lone is None else np.asarray(lone, bool).copy()

    def generate(tpu: float):
        atlas = xatlas.Atlas()
        main = np.nonzero(~lone)[0]
        if main.size:
            atlas.add_mesh(p32, np.ascontiguousarray(fcs[main], dtype=np.uint32))
        if lone.any():
            atlas.add_mesh(*_proxies(positions, fcs[lone]))
        po = xatlas.PackOptions()
        po.resolution = resolution
        po.padding = padding
        po.texels_per_unit = tpu
        co = xatlas.ChartOptions()
        for name, value in (chart or {}).items():
            setattr(co, name, type(getattr(co, name))(value))
        atlas.generate(co, po)
        return atlas

    atlas = generate(0.0)  # xatlas estimates the density from the resolution
    for _ in range(2):  # faces in no chart, or flattened to a point, are charted apart
        if lone.all():
            break
        main = np.nonzero(~lone)[0]
        _, idx, uvn = atlas.get_mesh(0)
        _, vchart = atlas.get_mesh_vertex_assignment(0)
        idx = idx.astype(np.int64).reshape(-1, 3)
        t = uvn.astype(np.float64)[idx] * resolution
        area = np.abs(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
        missing = (vchart.astype(np.int64)[idx] == NO_CHART).any(1) | (area <= 1e-9)
        if not missing.any():
            break
        lone[main[missing]] = True
        atlas = generate(0.0)
    best = _search_density(atlas, generate, resolution)
    if best is None:
        raise _PackFailed(f"could not pack the charts into one {resolution}² atlas "
                           f"(last try: {atlas.atlas_count} atlases of "
                           f"{atlas.width}×{atlas.height})")
    atlas = best
    w, h = atlas.width, atlas.height
    vmapping = np.zeros(0, np.int64)
    out_faces = np.zeros(fcs.shape, np.int64)
    texel = np.zeros((0, 2))
    vchart = np.zeros(0, np.int64)
    parts = [np.nonzero(~lone)[0], np.nonzero(lone)[0]]
    mesh = 0
    for which, sel in enumerate(parts):
        if sel.size == 0:
            continue
        vm, idx, uvn = atlas.get_mesh(mesh)
        _, vc = atlas.get_mesh_vertex_assignment(mesh)
        mesh += 1
        idx = idx.astype(np.int64).reshape(-1, 3)
        vm = vm.astype(np.int64)
        if which == 1:  # proxy vertex 3i + k is corner k of lone face i
            vm = fcs[sel].ravel()[vm]
        out_faces[sel] = idx + vmapping.size
        vmapping = np.concatenate([vmapping, vm])
        texel = np.concatenate([texel, uvn.astype(np.float64) * np.array([w, h], np.float64)])
        vc = vc.astype(np.int64)
        vchart = np.concatenate([vchart, np.where(vc == NO_CHART, vc, vc + (
            int(vchart[vchart != NO_CHART].max()) + 1 if (vchart != NO_CHART).any() else 0))])
    util = float(atlas.utilization) * (w * h) / float(resolution * resolution)
    return {"vmapping": vmapping, "faces": out_faces, "texel": texel, "vertex_chart": vchart,
            "utilization": np.float64(util),
            "texels_per_unit": np.float64(atlas.texels_per_unit),
            "proxy_faces": np.int64(lone.sum())}


def _proxies(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Separate equilateral triangles, one per face, with the face's longest edge (≥ a
    small fraction of the mesh), placed apart from each other (xatlas joins charts over
    colocated vertices).  Returns float32 positions (3F, 3) and uint32 faces (F, 3)."""
    p = positions[faces]
    edge = np.linalg.norm(p - p[:, [1, 2, 0]], axis=2).max(axis=1)
    ext = float(np.ptp(positions, axis=0).max())
    edge = np.maximum(edge, 1e-2 * (ext if ext > 0 else 1.0))  # above xatlas's area epsilon
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, np.sqrt(0.75), 0.0]])
    step = 2.0 * edge.max()
    origin = positions.max(axis=0) + step
    n = faces.shape[0]
    base = origin + np.column_stack([np.arange(n) * step, np.zeros(n), np.zeros(n)])
    verts = (base[:, None, :] + tri[None] * edge[:, None, None]).reshape(-1, 3)
    return (np.ascontiguousarray(verts, np.float32),
            np.arange(3 * n, dtype=np.uint32).reshape(-1, 3))


def _search_density(atlas, generate, resolution: int):
    """The atlas at the largest texel density tried that packs into one resolution² page.

    Stops once the page is :data:`PACK_FILL` full, after :data:`PACK_ATTEMPTS` packs; when
    none of those fit (many charts: a long tube at 256²), the density keeps halving, up to
    :data:`SHRINK_ATTEMPTS` more packs.  The atlas side grows about linearly with the
    density, which gives the next guess; [fit, fail] brackets it.  None when nothing fit.
    """
    best, fit, fail = None, 0.0, np.inf
    for attempt in range(PACK_ATTEMPTS + SHRINK_ATTEMPTS + 1):
        tpu, side = float(atlas.texels_per_unit), max(atlas.width, atlas.height)
        one = atlas.atlas_count == 1
        if one and side <= resolution:
            if tpu > fit:
                best, fit = atlas, tpu
            if side >= PACK_FILL * resolution:
                break
        else:
            fail = min(fail, tpu)
        if attempt >= PACK_ATTEMPTS + (SHRINK_ATTEMPTS if best is None else 0):
            break  # the last atlas generated has been judged
        if one:  # the side grows about linearly with the density
            guess = tpu * resolution / max(side, 1) * PACK_SHRINK
        else:  # several pages: shrink, fast while nothing fits yet
            guess = tpu * (0.5 if best is None and attempt >= PACK_ATTEMPTS - 1 else 0.9)
        if guess <= fit or guess >= fail:
            guess = 0.5 * (fit + fail) if np.isfinite(fail) else 1.1 * fit
        if not guess > 0:
            break
        atlas = generate(guess)
    return best


def main(argv: list[str] | None = None) -> int:
    """``python -m baker.pipeline.xatlas_child IN.npz OUT.npz``: the child process of
    :func:`baker.pipeline.unwrap.unwrap`."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        sys.stderr.write("usage: python -m baker.pipeline.xatlas_child IN.npz OUT.npz\n")
        return 2
    try:
        with np.load(args[0]) as z:
            chart = {k[6:]: z[k].item() for k in z.files if k.startswith("chart_")}
            res = xatlas_pack(z["positions"], z["faces"], int(z["resolution"]),
                              int(z["padding"]), chart, z["lone"] if "lone" in z.files else None)
        replace_via_temp(args[1], lambda tmp: np.savez(tmp, **res), keep_suffix=True)
    except _PackFailed as exc:
        sys.stderr.write(f"{type(exc).__name__}: {exc}\n")
        return _EXIT_NO_FIT
    except ImportError as exc:
        sys.stderr.write(f"{exc} (install xatlas: pip install 'xatlas>=0.0.9,<0.1')\n")
        return _EXIT_REPORTED
    except Exception as exc:  # noqa: BLE001 — reported to the parent (UnwrapError)
        sys.stderr.write(f"{type(exc).__name__}: {exc}\n")
        return _EXIT_REPORTED
    return 0


if __name__ == "__main__":
    sys.exit(main())
