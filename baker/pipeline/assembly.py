"""Assembling what is drawn into L's atlas from the cracked simulation mesh S.

Every S face lies inside one L face (``face_param``) and each S corner has barycentric
coordinates there (``corner_bary``), so its UV in L's atlas is exact:
``uv = Σ_j b_j · uv_L[j]``, and each S face is drawn inside the chart of its L face —
seams included, no search (the shared parameterisation, docs/baker.md).

What is drawn, in L's UV space:

* the surface of S after gap widening and curling.  Widening moves vertices along the
  surface; the UV of a moved vertex moves with it through its L face's Jacobian
  ``∂uv/∂p``, so the widened surface leaves *gaps* in UV space exactly where the cracks
  opened;
* the side walls (sim.post.side_walls) fill those gaps: rims at the displaced UVs of the
  crack sides, bottoms at the UVs of the original crack line.

Per-corner attributes: crack mask (0 surface, 1 wall), depth (0 … wall depth), the
tangent-space normal (the world normal of the cracked geometry expressed in L's tangent
frame, renormalised per texel after interpolation), curl height, the detail height of S
over L (non-zero when S was lifted onto the input surface), crack age (the normalised
birth time of each wall's own crack edge, 0 on the surface: :func:`crack_ages`) and a
per-cell value in [0, 1); the channels are :data:`baker.pipeline.maps.CHANNELS`.
Thin-line cracks (glaze) are drawn as lines of a texel width instead (:func:`crack_lines`),
carrying their edges' ages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim import SimResult, post
from sim.post import vertex_normals
from sim.post.walls import Walls

from . import raster
from .maps import CH_AGE, CH_CELL, CH_CURL, CH_DEPTH, CH_DETAIL, CH_MASK, CH_NX, CH_NZ, N_CHANNELS
from .output_mesh import OutputMesh
from .settings import BakeSettings


@dataclass(frozen=True)
class Drawable:
    """Unshared triangles to rasterise: ``uv`` (3T, 2), ``attributes`` (3T, C) float32,
    and ``l_face`` (T,) the L face each triangle is drawn through (its chart owns it)."""

    uv: np.ndarray
    attributes: np.ndarray
    l_face: np.ndarray

    @property
    def faces(self) -> np.ndarray:
        return np.arange(self.uv.shape[0], dtype=np.int64).reshape(-1, 3)


def cell_values(cell_ids: np.ndarray) -> np.ndarray:
    """A deterministic pseudo-random value in [0, 1) per cell id (golden-ratio hashing)."""
    return np.mod(cell_ids.astype(np.float64) * 0.6180339887498949 + 0.1234, 1.0)


def _uv_jacobians(L: OutputMesh) -> np.ndarray:
    """(m, 2, 3) ∂uv/∂p of each L face (maps in-plane 3-D offsets to UV offsets)."""
    p = L.positions[L.faces]
    t = L.uv[L.atlas_faces]
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=1)  # (m, 2, 3)
    d = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=2)  # (m, 2(uv), 2(edges))
    gram = np.einsum("mik,mjk->mij", e, e)
    ginv = np.linalg.inv(gram)
    return np.einsum("mue,mef,mfk->muk", d, ginv, e)


def surface_and_walls(L: OutputMesh, res: SimResult, surface_positions: np.ndarray,
                      curl_height: np.ndarray, walls: Walls | None,
                      normal_sign: float = 1.0,
                      shading_normals: np.ndarray | None = None,
                      period: tuple[float, float] | None = None) -> Drawable:
    """Per-corner UVs and attributes of the cracked surface and its walls.

    Parameters
    ----------
    L : the output mesh with its atlas and tangent frames.
    res : the simulation result on S (original positions, crack record, parameterisation).
    surface_positions : (N, 3) S vertex positions after widening and curling.
    curl_height : (N,) curl lift per S vertex (0 without curling).
    walls : side walls, or None (thin-line cracks: nothing is widened).
    normal_sign : +1 for OpenGL (+Y) normal maps, −1 for DirectX (−Y).
    shading_normals : (N, 3) the smooth surface's normal at each S vertex (the input's
        interpolated normal at the lifted point, :func:`baker.pipeline.lift.shading_normals`),
        or None when L is the input: then L's own interpolated normal is the base.
    period : (Lx, Ly) of a periodic (flat-torus) S, or None.  S's positions are then in
        the tile [0, Lx) × [0, Ly) and a face across the wrap has corners on opposite
        sides: every geometric difference (displacements, vertex normals, wall faces) is
        taken with the minimum-image offset, and L must be the unwrapped parameter mesh
        of :func:`baker.pipeline.tile_draw.unwrapped_param_mesh`.

    The normal of the cracked geometry is baked relative to the smooth surface: at each
    S corner the rotation taking S's uncracked (flat-faceted) vertex normal onto the
    smooth normal is applied to the cracked surface's normal and to the walls' normals,
    so away from cracks the map holds the smooth surface (flat where it is L itself, the
    input's detail over L where L was simplified) and near them what widening, curling
    and the walls changed.
    """
    faces = res.faces
    M = faces.shape[0]
    lf = res.face_param
    bary = res.corner_bary  # (M, 3, 3)
    uv0 = np.einsum("mkj,mjd->mkd", bary, L.uv[L.atlas_faces[lf]])  # (M, 3, 2)
    J = _uv_jacobians(L)[lf]  # (M, 2, 3)
    P0 = res.positions
    disp = minimum_image(surface_positions - P0, period)
    uv = uv0 + np.einsum("mud,mkd->mku", J, disp[faces])
    # L's frame and surface point at each S corner
    fr = L.frames
    corner_atlas = L.atlas_faces[lf]  # (M, 3)

    def interp(a):  # (k, 3) per atlas vertex → (M, 3, 3) per S corner
        return np.einsum("mkj,mjd->mkd", bary, a[corner_atlas])

    Tn, Bn, Nn = interp(fr.tangents[:, :3]), interp(fr.bitangents), interp(fr.normals)
    pL = np.einsum("mkj,mjd->mkd", bary, L.positions[L.faces[lf]])
    detail = np.einsum("mkd,mkd->mk", P0[faces] - pL, Nn)
    # the base: the smooth surface's normal at each corner, and the rotation onto it
    # from S's own uncracked normal (S is flat inside each L face: its facets must not show)
    if shading_normals is None:
        smooth = Nn / np.maximum(np.linalg.norm(Nn, axis=-1, keepdims=True), 1e-300)
    else:
        smooth = np.asarray(shading_normals, np.float64)[faces]
    n0 = _vertex_normals(P0, faces, period)
    flat = n0[faces]  # (M, 3, 3) S before cracking
    # widening slides vertices along the surface, which must not tilt it (sliding across
    # L's creases would); what tilts the surface is the curl's lift along the normal
    lifted = P0 + np.asarray(curl_height, np.float64)[:, None] * n0
    n_world = rotate_onto(_vertex_normals(lifted, faces, period)[faces], flat, smooth)

    age_norm = crack_ages(res)  # walls carry their own edge's; the surface 0
    cells = cell_values(post.cells(res))

    attr = np.zeros((M, 3, N_CHANNELS), np.float32)
    attr[:, :, CH_NX:CH_NZ + 1] = _tangent_space(n_world, Tn, Bn, Nn, normal_sign)
    attr[:, :, CH_CURL] = curl_height[faces]
    attr[:, :, CH_DETAIL] = detail
    attr[:, :, CH_CELL] = cells[:, None]
    uvs, attrs = [uv.reshape(-1, 2)], [attr.reshape(-1, N_CHANNELS)]
    l_face = [np.asarray(lf, np.int64)]
    if walls is not None and walls.faces.shape[0]:
        wuv, wat, wside = _walls(res, walls, uv0, uv, Tn, Bn, Nn, curl_height, age_norm,
                                 cells, normal_sign, (flat, smooth), period)
        uvs.append(wuv)
        attrs.append(wat)
        l_face.append(np.asarray(lf, np.int64)[wside])
    return Drawable(np.concatenate(uvs), np.concatenate(attrs).astype(np.float32),
                    np.concatenate(l_face))


def minimum_image(d: np.ndarray, period: tuple[float, float] | None) -> np.ndarray:
    """Offsets ``d`` (..., 3) with their x and y reduced to the nearest periodic image
    (|d_x| ≤ Lx/2, |d_y| ≤ Ly/2) on a flat torus of ``period`` (Lx, Ly); ``d`` itself when
    ``period`` is None."""
    if period is None:
        return d
    out = np.array(d, np.float64, copy=True)
    for k, length in enumerate(period):
        out[..., k] -= length * np.round(out[..., k] / length)
    return out


def unwrap_corners(corners: np.ndarray, period: tuple[float, float] | None) -> np.ndarray:
    """(M, 3, 3) triangle corners with corners 1 and 2 moved to the periodic image nearest
    corner 0 (faces smaller than half the tile: every simulation face), so a face across
    the wrap has its true shape; unchanged without a ``period``."""
    if period is None:
        return corners
    c0 = corners[:, :1]
    return c0 + minimum_image(corners - c0, period)


def _vertex_normals(positions: np.ndarray, faces: np.ndarray,
                    period: tuple[float, float] | None) -> np.ndarray:
    """(N, 3) area-weighted unit vertex normals (:func:`sim.post.vertex_normals`); on a
    flat torus from each face's own unwrapped corners (:func:`unwrap_corners`)."""
    if period is None:
        return vertex_normals(positions, faces)
    c = unwrap_corners(positions[faces], period)
    fn = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    acc = np.zeros((positions.shape[0], 3))
    for k in range(3):
        np.add.at(acc, faces[:, k], fn)
    ln = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, ln, out=np.zeros_like(acc), where=ln > 0)


def rotate_onto(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``v`` (…, 3) rotated by the smallest rotation taking unit ``a`` onto unit ``b``
    (Rodrigues: R v = v + w × v + w × (w × v) / (1 + a·b), w = a × b); rows where a and
    b are opposite (a fold) or ``a`` is zero are returned as ``b``."""
    w = np.cross(a, b)
    c = np.einsum("...d,...d->...", a, b)[..., None]
    ok = c > -1.0 + 1e-9
    wv = np.cross(w, v)
    out = v + wv + np.cross(w, wv) / np.where(ok, 1.0 + c, 1.0)
    return np.where(ok & (np.linalg.norm(a, axis=-1, keepdims=True) > 0), out, b)


def _tangent_space(n, T, B, N, sign):
    """Tangent-space components (x, ±y, z) of world normals ``n`` (…, 3) in the frames
    (T, B, N) interpolated at the corners (not orthonormal there): the solution of
    n = x T + y B + z N, which is how a renderer rebuilds the normal from the map and its
    interpolated frame, so a map of (0, 0, 1) shades exactly with the interpolated normal.
    Where the frame is near-singular, the projections (n·T, n·B, n·N) instead."""
    M = np.stack([T, B, N], axis=-1)  # columns T, B, N
    det = np.linalg.det(M)
    ok = np.abs(det) > 1e-6 * np.prod(np.linalg.norm(M, axis=-2), axis=-1)
    Ms = np.where(ok[..., None, None], M, np.eye(3))
    x = np.linalg.solve(Ms, n[..., None])[..., 0]
    proj = np.stack([np.einsum("...d,...d->...", n, T), np.einsum("...d,...d->...", n, B),
                     np.einsum("...d,...d->...", n, N)], axis=-1)
    ts = np.where(ok[..., None], x, proj)
    ts[..., 1] *= sign
    return ts / np.maximum(np.linalg.norm(ts, axis=-1, keepdims=True), 1e-12)


def side_faces(res: SimResult) -> np.ndarray:
    """(E, 2) the surface face holding each crack edge's side a / side b (−1 if none)."""
    faces = res.faces
    n = np.int64(res.positions.shape[0])
    he = (faces.astype(np.int64) * n + np.roll(faces, -1, axis=1)).ravel()  # a→b keys
    order = np.argsort(he, kind="stable")
    keys = he[order]
    out = -np.ones((res.crack_roots.shape[0], 2), np.int64)
    for s, side in enumerate((res.crack_side_a, res.crack_side_b)):
        a, b = side[:, 0].astype(np.int64), side[:, 1].astype(np.int64)
        for q in (a * n + b, b * n + a):
            i = np.clip(np.searchsorted(keys, q), 0, keys.size - 1)
            hit = (keys[i] == q) & (a >= 0) & (out[:, s] < 0)
            out[hit, s] = order[i[hit]] // 3
    return out


def _walls(res, walls, uv0, uv, Tn, Bn, Nn, curl_height, age_norm, cells, sign, base,
           period=None):
    """UVs and attributes of wall triangles, each mapped through the surface face on its
    side of the crack: rims at that face's displaced corner UVs, bottoms at its original
    (crack-line) UVs; their normals rotated with that face's corner from S's flat normal
    onto the smooth one (``base`` = (flat, smooth), (M, 3, 3) each).  Returns UVs (3W, 2),
    attributes (3W, C) and the surface face of each wall triangle (W,)."""
    sf = side_faces(res)
    f = sf[walls.face_edge, walls.face_side]  # (W,)
    keep = f >= 0
    wf, f = walls.faces[keep], f[keep]
    edge = walls.face_edge[keep]
    fv = res.faces[f]  # (W, 3) the surface face's vertices
    src = walls.source_vertex[wf]  # (W, 3) rim: surface vertex, bottom: −1
    rim = src >= 0
    root_f = res.vertex_root[fv]
    corner = np.where(rim, np.argmax(fv[:, None, :] == src[:, :, None], axis=2),
                      np.argmax(root_f[:, None, :] == walls.vertex_root[wf][:, :, None], axis=2))
    rows = np.repeat(f[:, None], 3, axis=1)
    wuv = np.where(rim[..., None], uv[rows, corner], uv0[rows, corner])
    wp = unwrap_corners(walls.positions[wf], period)
    fn = np.cross(wp[:, 1] - wp[:, 0], wp[:, 2] - wp[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    W = wf.shape[0]
    wat = np.zeros((W, 3, N_CHANNELS), np.float32)
    wat[..., CH_MASK] = 1.0
    wat[..., CH_DEPTH] = walls.depth[wf]
    flat, smooth = base
    fn = rotate_onto(np.repeat(fn[:, None], 3, axis=1), flat[rows, corner], smooth[rows, corner])
    wat[..., CH_NX:CH_NZ + 1] = _tangent_space(fn,
                                               Tn[rows, corner], Bn[rows, corner],
                                               Nn[rows, corner], sign)
    wat[..., CH_CURL] = np.where(rim, curl_height[np.maximum(src, 0)], 0.0)
    wat[..., CH_AGE] = age_norm[edge][:, None]
    wat[..., CH_CELL] = cells[f][:, None]
    return wuv.reshape(-1, 2), wat.reshape(-1, N_CHANNELS), f


def crack_ages(res: SimResult) -> np.ndarray:
    """(E,) the normalised birth time of every crack edge: its simulated time of birth over
    the latest (0–1; all 0 when every crack was born at time 0).

    The crack-age map carries this value on crack texels only and 0 elsewhere, so it is
    constant along each stretch of a crack born in one event and changes only where
    birth times change (the map used to hold the nearest crack's age everywhere, an
    interpolated per-vertex field with star-shaped spikes between cracks).
    """
    t_max = float(res.crack_time.max()) if res.crack_time.size else 0.0
    return res.crack_time / t_max if t_max > 0 else np.zeros_like(res.crack_time)


def crack_lines(L: OutputMesh, res: SimResult, settings: BakeSettings,
                charts: np.ndarray | None = None, prior: np.ndarray | None = None
                ) -> raster.Raster:
    """Thin anti-aliased crack lines (§5, glaze) drawn in UV space, ``line_width_px``
    texels wide: the coverage, and each line's normalised birth time as its value.
    With ``charts`` (a chart per L face) and ``prior`` (the texels' owners) a line enters
    only its own chart's texels."""
    pts, idx, age, face = crack_line_segments(L, res, with_faces=True)
    owner = None if charts is None else charts[res.face_param[face]]
    return raster.rasterize_line_values(pts, idx, age, settings.resolution,
                                        settings.line_width_px,
                                        supersample=settings.supersample, owner=owner,
                                        prior=None if charts is None else prior)


def crack_line_segments(L: OutputMesh, res: SimResult, *, with_faces: bool = False):
    """The crack edges as UV segments: (2S, 2) end points (each segment's UVs taken in one
    face that holds it), (S, 2) indices and (S, 1) normalised birth times; with
    ``with_faces`` also (S,) the S face each segment was taken in."""
    faces = res.faces
    uv0 = np.einsum("mkj,mjd->mkd", res.corner_bary, L.uv[L.atlas_faces[res.face_param]])
    seg_uv, seg_edge, seg_face = [], [], []
    lookup: dict[tuple[int, int], tuple[int, int, int]] = {}
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            lookup.setdefault((a, b), (f, k, (k + 1) % 3))
    for e, (a, b) in enumerate(res.crack_side_a.tolist()):
        hit = lookup.get((a, b)) or lookup.get((b, a))
        if hit is None:
            continue
        f, i, j = hit
        seg_uv.append((uv0[f, i], uv0[f, j]) if (a, b) in lookup else (uv0[f, j], uv0[f, i]))
        seg_edge.append(e)
        seg_face.append(f)
    pts = np.asarray(seg_uv, np.float64).reshape(-1, 2)
    idx = np.arange(pts.shape[0], dtype=np.int64).reshape(-1, 2)
    age = crack_ages(res)[np.asarray(seg_edge, np.int64)][:, None]
    if with_faces:
        return pts, idx, age, np.asarray(seg_face, np.int64)
    return pts, idx, age
