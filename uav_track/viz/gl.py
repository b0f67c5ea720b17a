"""MuJoCo's OpenGL backend: chosen before mujoco is imported, and a one-line install hint
when it cannot load.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first imported;
:func:`select_gl_backend` (called on ``import uav_track``) sets it to ``egl`` where libEGL
exists, else ``osmesa`` where libOSMesa exists, unless the user chose one. This module
imports nothing of uav_track, so every module can use it.
"""

from __future__ import annotations

import ctypes.util
import os
import platform

GL_BACKENDS = ("egl", "osmesa")
# The MUJOCO_GL values MuJoCo accepts (mujoco/rendering/classic/gl_context.py): these switch
# rendering off, the others pick a backend.
_DISABLED = ("disable", "disabled", "off", "false", "0")
_ACCEPTED = ("enable", "enabled", "on", "true", "1", "glfw", "") + {
    "Linux": ("glx", "egl", "osmesa"), "Windows": ("wgl",), "Darwin": ("cgl",)}.get(
        platform.system(), ())
INSTALL_HINT = {
    "egl": "install Mesa's EGL: apt-get install libegl1 libgl1-mesa-dri",
    "osmesa": "install OSMesa: apt-get install libosmesa6",
}


def select_gl_backend() -> str:
    """Choose MuJoCo's GL backend before mujoco is imported; the user's choice wins."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            return backend
    os.environ["MUJOCO_GL"] = "egl"  # the renderer will say what to install
    return "egl"


def _gl_hint() -> tuple[str, str]:
    """The user's ``MUJOCO_GL`` and what to do about it (one clause, no full stop)."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower().strip()
    hint = INSTALL_HINT.get(
        backend, f"set MUJOCO_GL to one of {', '.join(GL_BACKENDS)} (or unset it)")
    return backend, hint


def _first_line(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def gl_error(exc: BaseException) -> RuntimeError:
    backend, hint = _gl_hint()
    return RuntimeError(
        f"MuJoCo could not open an offscreen OpenGL context with MUJOCO_GL={backend!r} "
        f"({_first_line(exc)}). To render headless, {hint}; or set MUJOCO_GL=osmesa "
        "(apt-get install libosmesa6) to use software rendering."
    )


def import_mujoco():
    """``import mujoco`` with its backend chosen first; a failure is one RuntimeError line.

    MuJoCo sets up the GL backend named by ``MUJOCO_GL`` at import, so an unknown name
    (RuntimeError) or a backend whose library is missing (e.g. OSMesa: AttributeError from
    PyOpenGL) fails even a run that never renders. Every uav-track module imports mujoco
    through here so that the user sees the install hint instead of a traceback.
    """
    select_gl_backend()
    try:
        import mujoco
    except Exception as e:  # anything raised while mujoco sets up its GL backend
        backend, hint = _gl_hint()
        raise RuntimeError(
            f"MuJoCo failed to import with MUJOCO_GL={backend!r} ({_first_line(e)}); "
            f"{hint}, or set MUJOCO_GL=disable when nothing is rendered"
        ) from e
    return mujoco


def check_render_backend() -> None:
    """One RuntimeError line now if MuJoCo cannot render offscreen, so that a command that
    renders fails before it prints progress or flies a path it cannot draw.

    Checks the ``MUJOCO_GL`` name (again: mujoco reads it once, at import, so a process that
    imported it earlier would not notice a bad value) and opens, then frees, a 1x1 context.
    """
    mujoco = import_mujoco()
    backend, hint = _gl_hint()
    if backend in _DISABLED:
        raise RuntimeError(f"MUJOCO_GL={backend!r} turns MuJoCo's rendering off; {hint}")
    if backend not in _ACCEPTED:
        raise RuntimeError(f"MUJOCO_GL={backend!r} is not an OpenGL backend MuJoCo knows; "
                           f"{hint}")
    try:
        mujoco.GLContext(1, 1).free()
    except Exception as e:  # the backend's library is missing, or no context can be made
        raise gl_error(e) from e
