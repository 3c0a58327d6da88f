"""Offscreen rendering of a preview :class:`~baker.app.preview.scene.Scene` with moderngl
on the baker's EGL context (:func:`baker.pipeline.raster.gl_context`).

Shading is in linear light (the GLSL is in ``shaders/preview.vert`` and
``shaders/preview.frag``): the base colour texture is sampled through an ``SRGB8_ALPHA8``
texture (decoded by the GL, mipmaps built in linear), the normal is ``TBN · n`` with
``B = cross(N, T) · w``, then a camera-attached directional key light (upper left), a
weaker fill (right, below) and an ambient term scaled by occlusion, plus a Blinn-Phong
specular whose exponent and strength fall with roughness (F0 = 0.04, mixed to the base
colour by ``metallic``).  The camera frames the bounding sphere (30° vertical field of
view, 15° elevation; a caller may raise it, as the preview of a tile does) at azimuths ``30° + 360° k / views`` about +Y.  Each view is drawn
with 4× MSAA (when the GL offers it) at 2× the output size into a float32 target,
box-filtered 2 × 2.  The background is the constant :data:`BACKGROUND` (linear).

Determinism: the same scene gives the same pixels (the GL draws the same primitives in
the same order; no time or randomness enters).  The only moderngl importer besides
:mod:`baker.pipeline.raster`.
"""

from __future__ import annotations

import math
from importlib.resources import files

import numpy as np

from .scene import Scene, Texture, unit

#: Background colour, linear RGB.
BACKGROUND = (0.045, 0.047, 0.052)
#: Supersampling factor per axis on top of MSAA.
SUPERSAMPLE = 2
#: MSAA samples requested (fewer when the GL offers fewer).
MSAA_SAMPLES = 4
#: Camera: vertical field of view and elevation, degrees; azimuth of the first view.
FOV_DEG = 30.0
ELEVATION_DEG = 15.0
FIRST_AZIMUTH_DEG = 30.0

_GL_SRGB8_ALPHA8 = 0x8C43


def _shader(name: str) -> str:
    return files(__package__).joinpath("shaders", name).read_text(encoding="utf-8")


def _look_at(eye, target, up):
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _perspective(fovy_deg, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def _bounding_sphere(pos: np.ndarray) -> tuple[np.ndarray, float]:
    centre = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
    radius = float(np.max(np.linalg.norm(pos - centre, axis=1)))
    return centre, max(radius, 1e-9)


def _upload(ctx, tex: Texture | None, fallback) -> object:
    import moderngl

    if tex is None:
        px = np.array([[fallback]], np.uint8)
        srgb = False
    else:
        px, srgb = tex.pixels, tex.srgb
    h, w = px.shape[:2]
    limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
    step = 1
    while max(h, w) // step > limit:
        step *= 2
    px = np.ascontiguousarray(px[::step, ::step])
    h, w = px.shape[:2]
    kwargs = {"internal_format": _GL_SRGB8_ALPHA8} if srgb else {}
    t = ctx.texture((w, h), 4, px.tobytes(), dtype="f1", **kwargs)
    t.repeat_x = t.repeat_y = True
    t.build_mipmaps()
    t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    t.anisotropy = 8.0   # moderngl clamps to the GL's maximum
    return t


def render_views(scene: Scene, size: int, views: int,
                 elevation_deg: float = ELEVATION_DEG) -> np.ndarray:
    """Linear RGB (size, size · views, 3) float64 of ``scene`` from ``views`` azimuths,
    the camera ``elevation_deg`` above the horizon (default: the turntable's)."""
    import moderngl

    from baker.pipeline.raster import gl_context

    ctx = gl_context()
    max_rb = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE", 16384))
    ss = SUPERSAMPLE if size * SUPERSAMPLE <= max_rb else 1
    if size * ss > max_rb:
        raise ValueError(f"size: {size} exceeds the GL's renderbuffer limit {max_rb}")
    samples = min(MSAA_SAMPLES, int(ctx.max_samples))
    samples = samples if samples >= 2 else 0
    side = size * ss

    n = len(scene.positions)
    tangents = scene.tangents if scene.tangents is not None else np.zeros((n, 4))
    data = np.ascontiguousarray(np.hstack([
        scene.positions, unit(scene.normals), tangents, scene.uv]).astype(np.float32))
    resources = []

    def keep(obj):
        resources.append(obj)
        return obj

    try:
        prog = keep(ctx.program(vertex_shader=_shader("preview.vert"),
                                fragment_shader=_shader("preview.frag")))
        vbo = keep(ctx.buffer(data.tobytes()))
        vao = keep(ctx.vertex_array(prog, [(vbo, "3f 3f 4f 2f", "in_pos", "in_nrm", "in_tan",
                                            "in_uv")]))
        textures = {
            "u_base": keep(_upload(ctx, scene.base, (255, 255, 255, 255))),
            "u_normal": keep(_upload(ctx, scene.normal, (128, 128, 255, 255))),
            "u_occ": keep(_upload(ctx, scene.occlusion, (255, 255, 255, 255))),
            "u_rough": keep(_upload(ctx, scene.rough, (255, 255, 255, 255))),
        }
        for location, (name, tex) in enumerate(textures.items()):
            tex.use(location=location)
            prog[name].value = location
        uniforms = {
            "u_base_factor": tuple(scene.base_factor),
            "u_nscale": tuple(scene.normal_scale), "u_nbias": tuple(scene.normal_bias),
            "u_use_normal": int(scene.normal is not None and scene.tangents is not None),
            "u_occ_ch": int(scene.occlusion_channel),
            "u_occ_strength": float(scene.occlusion_strength),
            "u_rough_ch": int(scene.rough_channel), "u_metal_ch": int(scene.metal_channel),
            "u_metal_tex": int(scene.metal_from_texture and scene.rough is not None),
            "u_rough_factor": float(scene.roughness_factor),
            "u_metal_factor": float(scene.metallic_factor),
        }
        for name, value in uniforms.items():
            if name in prog:
                prog[name].value = value

        color_ms = keep(ctx.renderbuffer((side, side), 4, samples=samples, dtype="f4"))
        depth_ms = keep(ctx.depth_renderbuffer((side, side), samples=samples))
        fbo_ms = keep(ctx.framebuffer(color_attachments=[color_ms], depth_attachment=depth_ms))
        if samples:
            color = keep(ctx.renderbuffer((side, side), 4, dtype="f4"))
            fbo = keep(ctx.framebuffer(color_attachments=[color]))
        else:
            fbo = fbo_ms

        centre, radius = _bounding_sphere(scene.positions)
        dist = radius / math.sin(math.radians(FOV_DEG) / 2.0) * 1.08
        near, far = max(dist - radius * 1.5, dist * 1e-3), dist + radius * 1.5
        proj = _perspective(FOV_DEG, 1.0, near, far)
        elev = math.radians(elevation_deg)
        up = np.array([0.0, 1.0, 0.0])
        out = np.empty((size, size * views, 3), np.float64)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        for k in range(views):
            az = math.radians(FIRST_AZIMUTH_DEG + 360.0 * k / views)
            offset = np.array([math.sin(az) * math.cos(elev), math.sin(elev),
                               math.cos(az) * math.cos(elev)])
            eye = centre + dist * offset
            view = _look_at(eye, centre, up)
            cam_to_world = np.linalg.inv(view)[:3, :3]
            key = cam_to_world @ np.array([-0.55, 0.65, 0.55])
            fill = cam_to_world @ np.array([0.7, -0.25, 0.45])
            prog["u_view_proj"].write((proj @ view).T.astype("f4").tobytes())
            prog["u_eye"].value = tuple(eye)
            prog["u_key_dir"].value = tuple(key / np.linalg.norm(key))
            prog["u_fill_dir"].value = tuple(fill / np.linalg.norm(fill))
            fbo_ms.use()
            ctx.viewport = (0, 0, side, side)
            fbo_ms.clear(*BACKGROUND, 1.0, depth=1.0)
            vao.render(moderngl.TRIANGLES)
            if samples:
                ctx.copy_framebuffer(fbo, fbo_ms)
            raw = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32)
            img = raw.reshape(side, side, 4)[::-1, :, :3].astype(np.float64)
            img = img.reshape(size, ss, size, ss, 3).mean(axis=(1, 3))
            out[:, k * size:(k + 1) * size] = img
        return out
    finally:
        ctx.disable(moderngl.DEPTH_TEST)
        for obj in reversed(resources):
            obj.release()
