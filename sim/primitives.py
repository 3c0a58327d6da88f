"""Procedural meshes for defaults, tests and benchmarks (no files)."""

from __future__ import annotations

import numpy as np


def plane(cells: int = 99, size: float = 1.0, jitter: float = 0.25,
          rng: np.random.Generator | int | None = 0) -> tuple[np.ndarray, np.ndarray]:
    """A square plane in z = 0 triangulated from a ``cells × cells`` grid.

    ``2·cells²`` triangles: 99 cells give 19,602, the paper's Fig. 11 mud mesh.  Interior
    vertices are jittered by up to ``jitter`` × the cell size and every quad's diagonal is
    chosen at random, so the mesh is unstructured enough not to imprint grid directions
    on the cracks (§4.2: the paper avoids identically uniform conditions).

    Returns
    -------
    positions : (N, 3) float64, faces : (M, 3) int64 (counter-clockwise seen from +z).
    """
    if cells < 1:
        raise ValueError(f"cells: expected ≥ 1, got {cells}")
    if not 0 <= jitter < 0.5:
        raise ValueError(f"jitter: expected in [0, 0.5), got {jitter}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    n = cells + 1
    h = size / cells
    ij = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2)
    xy = ij * h - 0.5 * size
    if jitter > 0:
        interior = (ij > 0).all(1) & (ij < cells).all(1)
        xy[interior] += rng.uniform(-jitter * h, jitter * h, size=(interior.sum(), 2))
    pos = np.column_stack([xy, np.zeros(len(xy))])
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    v00 = (i * n + j).ravel()
    v10 = ((i + 1) * n + j).ravel()
    v01 = (i * n + j + 1).ravel()
    v11 = ((i + 1) * n + j + 1).ravel()
    flip = rng.random(v00.size) < 0.5 if jitter > 0 else np.zeros(v00.size, bool)
    a = np.where(flip[:, None], np.column_stack([v00, v10, v01]), np.column_stack([v00, v10, v11]))
    b = np.where(flip[:, None], np.column_stack([v10, v11, v01]), np.column_stack([v00, v11, v01]))
    faces = np.empty((2 * v00.size, 3), np.int64)
    faces[0::2] = a
    faces[1::2] = b
    return pos, faces


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A closed sphere from a subdivided icosahedron (``20·4^s`` triangles)."""
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                 float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]], np.int64)
    verts = [x / np.linalg.norm(x) for x in v]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (a, b) if a < b else (b, a)
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = np.array(nf, np.int64)
    return radius * np.array(verts), f


def cylinder(around: int = 48, up: int = 32, radius: float = 0.3, height: float = 1.0,
             jitter: float = 0.2, rng: np.random.Generator | int | None = 0
             ) -> tuple[np.ndarray, np.ndarray]:
    """An open tube around the z axis from z = 0 to ``height`` (a cup wall without base).

    ``2·around·up`` triangles, outward normals; rows of vertices are jittered along the
    surface by up to ``jitter`` × the cell size (the rims stay straight) and each quad's
    diagonal is random, as in :func:`plane`.
    """
    if around < 3 or up < 1:
        raise ValueError(f"cylinder: expected around ≥ 3 and up ≥ 1, got {around}, {up}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    i, j = np.meshgrid(np.arange(around), np.arange(up + 1), indexing="ij")
    theta = (i + 0.0) * 2 * np.pi / around
    z = j * (height / up)
    if jitter > 0:
        theta = theta + rng.uniform(-jitter, jitter, theta.shape) * 2 * np.pi / around
        inner = (j > 0) & (j < up)
        z = z + inner * rng.uniform(-jitter, jitter, z.shape) * height / up
    pos = np.column_stack([radius * np.cos(theta).ravel(), radius * np.sin(theta).ravel(),
                           z.ravel()])
    idx = lambda a, b: (a % around) * (up + 1) + b  # noqa: E731
    a, b = np.meshgrid(np.arange(around), np.arange(up), indexing="ij")
    a, b = a.ravel(), b.ravel()
    v00, v10, v01, v11 = idx(a, b), idx(a + 1, b), idx(a, b + 1), idx(a + 1, b + 1)
    flip = rng.random(a.size) < 0.5 if jitter > 0 else np.zeros(a.size, bool)
    t1 = np.where(flip[:, None], np.column_stack([v00, v10, v01]), np.column_stack([v00, v10, v11]))
    t2 = np.where(flip[:, None], np.column_stack([v10, v11, v01]), np.column_stack([v00, v11, v01]))
    faces = np.empty((2 * a.size, 3), np.int64)
    faces[0::2] = t1
    faces[1::2] = t2
    return pos, faces


def isotropic_plane(edge: float, size: float = 1.0, seed: int = 0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """A square plane in z = 0 meshed isotropically (:func:`sim.isomesh.isotropic_mesh`).

    Blue-noise vertices and Delaunay triangles of edge ≈ ``edge`` over two triangles
    (the square's diagonal from (−s/2, −s/2) to (s/2, s/2) is the only line of edges it
    keeps): no preferred direction, unlike :func:`plane`'s grid.

    Returns
    -------
    positions : (N, 3) float64, faces : (M, 3) int64 (counter-clockwise seen from +z).
    """
    from .isomesh import isotropic_mesh

    h = 0.5 * size
    quad = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
    S = isotropic_mesh(quad, np.array([[0, 1, 2], [0, 2, 3]]), edge, seed=seed)
    return S.positions, S.faces


def isotropic_cylinder(edge: float, radius: float = 0.3, height: float = 1.0, seed: int = 0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """An open tube around the z axis from z = 0 to ``height`` meshed isotropically.

    The unrolled wall (circumference × height) is meshed by
    :func:`sim.isomesh.isotropic_mesh` in its own flat coordinates over a coarse
    parameter mesh (eight columns, the seam closed), then rolled up exactly: every
    vertex lies on the cylinder, the rims are straight, edges have no preferred
    direction (unlike :func:`cylinder`'s rows and columns).  Outward normals.
    """
    from .isomesh import isotropic_mesh

    if not (edge > 0 and radius > 0 and height > 0):
        raise ValueError(f"isotropic_cylinder: expected edge, radius, height > 0, got "
                         f"{edge}, {radius}, {height}")
    cols = 8
    circ = 2.0 * np.pi * radius
    i = np.arange(cols)
    # parameter mesh: 2 rows of vertices, column c at u = c·circ/cols (column 8 ≡ 0)
    u = np.concatenate([i, i]) * circ / cols
    z = np.repeat([0.0, height], cols)
    Lp = np.column_stack([u, z, np.zeros(2 * cols)])  # only for ids; geometry below
    a, b = i, (i + 1) % cols
    F = np.concatenate([np.column_stack([a, b, b + cols]), np.column_stack([a, b + cols, a + cols])])
    uu = np.concatenate([np.column_stack([i, i + 1, i + 1]), np.column_stack([i, i + 1, i])])
    zz = np.concatenate([np.column_stack([np.zeros(cols), np.zeros(cols), np.ones(cols)]),
                         np.column_stack([np.zeros(cols), np.ones(cols), np.ones(cols)])])
    xy = np.stack([uu * circ / cols, zz * height], axis=2)  # (2·cols, 3, 2) unrolled
    S = isotropic_mesh(Lp, F, edge, corner_xy=xy, seed=seed)
    uv = np.einsum("mkj,mjd->mkd", S.corner_bary, xy[S.face_param])  # per corner
    flat = np.zeros((S.positions.shape[0], 2))
    flat[S.faces.ravel()] = uv.reshape(-1, 2)  # a vertex's u is the same from any face, mod circ
    theta = flat[:, 0] / radius
    pos = np.column_stack([radius * np.cos(theta), radius * np.sin(theta), flat[:, 1]])
    return pos, S.faces
