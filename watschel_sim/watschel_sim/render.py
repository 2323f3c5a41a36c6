"""Offscreen rendering of a twin run to PNG and MP4 (no display needed).

MuJoCo picks its GL backend when it is first imported, so call `select_gl()` before anything imports
mujoco: it keeps $MUJOCO_GL if set, else uses EGL (Mesa llvmpipe on the CPU) when an EGL context
can be made, else OSMesa.
"""
from __future__ import annotations

import os
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np

_PROBE = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"


def gl_works(backend: str) -> bool:
    env = dict(os.environ, MUJOCO_GL=backend)
    if backend == "egl":
        env.setdefault("PYOPENGL_PLATFORM", "egl")
    elif backend == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    try:
        return subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def available_gl() -> str:
    """The offscreen backend a new process can use (egl, else osmesa), probed in subprocesses; $MUJOCO_GL wins."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    for backend in ("egl", "osmesa"):
        if gl_works(backend):
            return backend
    raise RuntimeError("no offscreen OpenGL: neither EGL nor OSMesa works "
                       "(Debian: apt-get install libegl1 libgl1-mesa-dri, or libosmesa6)")


def select_gl() -> str:
    """Set MUJOCO_GL (egl, falling back to osmesa) unless the user chose one; returns the backend."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if "mujoco" in sys.modules:
        raise RuntimeError("select_gl() must run before mujoco is imported")
    backend = available_gl()
    os.environ["MUJOCO_GL"] = backend
    if backend == "osmesa":
        os.environ["PYOPENGL_PLATFORM"] = "osmesa"
    return backend


def render_frames(twin, run, fps: float = 30.0, width: int = 640, height: int = 480, distance: float = 0.4,
                  azimuth: float = 135.0, elevation: float = -15.0, show_gcom: bool = True):
    """Yield (time, RGB frame) at `fps` from a recorded Run; the camera follows the CoM."""
    import mujoco  # here, not at the top: select_gl() must set MUJOCO_GL before mujoco is first imported

    m = twin.model
    d = mujoco.MjData(m)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
    opt = mujoco.MjvOption()
    dt = float(run.time[1] - run.time[0]) if len(run.time) > 1 else m.opt.timestep
    stride = max(1, int(round(1.0 / (fps * dt))))
    renderer = mujoco.Renderer(m, height=height, width=width)
    try:
        for k in range(0, len(run.time), stride):
            d.qpos[:] = twin.recorded_qpos(run, k)
            mujoco.mj_forward(m, d)
            cam.lookat[:] = [run.gcom[k, 0], run.gcom[k, 1], 0.05]
            renderer.update_scene(d, camera=cam, scene_option=opt)
            if show_gcom and renderer.scene.ngeom < renderer.scene.maxgeom:
                g = renderer.scene.geoms[renderer.scene.ngeom]  # gCoM marker on the floor
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.003, 0.003, 0.0005]),
                                    np.array([run.gcom[k, 0], run.gcom[k, 1], 0.0005]), np.eye(3).ravel(),
                                    np.array([0.1, 0.9, 0.1, 1.0], np.float32))
                renderer.scene.ngeom += 1
            yield float(run.time[k]), renderer.render().copy()
    finally:
        renderer.close()


def write_video(twin, run, mp4: str | os.PathLike | None, png: str | os.PathLike | None = None,
                png_time: float | None = None, fps: float = 30.0, width: int = 640, height: int = 480) -> dict:
    """Write the run as MP4 (H.264 via imageio-ffmpeg) and one PNG frame (at png_time, default mid-run)."""
    want = run.duration / 2 if png_time is None else png_time
    best, best_dt, n = None, np.inf, 0
    writer = imageio.get_writer(str(mp4), fps=fps, codec="libx264", quality=7, macro_block_size=16) if mp4 else None
    try:
        for t, frame in render_frames(twin, run, fps=fps, width=width, height=height):
            n += 1
            if writer is not None:
                writer.append_data(frame)
            if abs(t - want) < best_dt:
                best, best_dt = frame, abs(t - want)
    finally:
        if writer is not None:
            writer.close()
    if png is not None and best is not None:
        imageio.imwrite(str(png), best)
    return {"frames": n, "mp4": str(mp4) if mp4 else None, "png": str(png) if png else None,
            "png_time_s": want, "backend": os.environ.get("MUJOCO_GL", "")}

