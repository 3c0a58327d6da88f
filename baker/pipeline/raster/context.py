"""The process's headless OpenGL context (moderngl over EGL) and its compiled programs.

Created on first use and cached: one context per process (batch workers make their own).
Mesa's llvmpipe gives a software renderer without a GPU.
"""

from __future__ import annotations

from collections.abc import Callable

_INSTALL_HINT = (
    "baker.pipeline.raster needs an OpenGL 3.3 context through EGL. Install moderngl "
    "(pip install 'moderngl>=5.10,<6') and an EGL driver: on Debian/Ubuntu "
    "`apt-get install libegl1 libgl1-mesa-dri` gives Mesa's llvmpipe software renderer "
    "(no GPU needed); on a GPU machine install its driver with EGL support."
)


class EGLUnavailable(RuntimeError):
    """moderngl is missing or no headless (EGL) OpenGL 3.3 context can be created.

    The message says what to install.
    """


_CONTEXT = None          # the process's moderngl context, created on first use
_PROGRAMS: dict = {}     # compiled programs of _CONTEXT, keyed by layout


def _create_context():
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise EGLUnavailable(f"{_INSTALL_HINT} (moderngl cannot be imported: {exc})") from exc
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as exc:  # moderngl raises plain Exception subclasses from glcontext
        raise EGLUnavailable(f"{_INSTALL_HINT} (creating the EGL context failed: {exc})") from exc


def gl_context():
    """Return the process's standalone EGL moderngl context (created once, then cached).

    Returns
    -------
    moderngl.Context
        An OpenGL ≥ 3.3 core context without a window.

    Raises
    ------
    EGLUnavailable
        When moderngl is not installed or no EGL context can be created; the message says
        what to install.
    """
    global _CONTEXT
    if _CONTEXT is None:
        ctx = _create_context()
        _PROGRAMS.clear()
        _CONTEXT = ctx
    return _CONTEXT


def renderer_info() -> str:
    """Return the ``GL_RENDERER`` string of :func:`gl_context`.

    E.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"`` for Mesa's software renderer.
    """
    return str(gl_context().info["GL_RENDERER"])


def program(key: tuple, sources: Callable[[], tuple[str, str]]):
    """The program ``key`` of the current context, compiled from ``sources()`` (vertex and
    fragment shader) on first use."""
    ctx = gl_context()
    prog = _PROGRAMS.get(key)
    if prog is None:
        vs, fs = sources()
        prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
        _PROGRAMS[key] = prog
    return prog
