"""Short videos of the arm, rendered headless (``MUJOCO_GL=egl`` must be set before ``import mujoco``).

Rendering costs 3-7 ms a frame at 480x360 here with shadows off (the scene
sets ``shadowsize="0"``); a 5 s clip at 25 fps is about a second of work.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

FPS = 25  # [frames/s]


def default_camera() -> mujoco.MjvCamera:
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (0.4, 0.0, 0.42)
    camera.distance = 1.3
    camera.azimuth = 110.0
    camera.elevation = -28.0
    return camera


def render_qpos(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    times: np.ndarray | None = None,
    fps: int = FPS,
    width: int = 480,
    height: int = 360,
    camera: mujoco.MjvCamera | None = None,
) -> list[np.ndarray]:
    """Frames (list of (height, width, 3) uint8) of the arm through the postures ``qpos`` (N, nq).

    With ``times`` (N,) [s] the frames are sampled at ``fps``; otherwise every posture is a frame.
    """
    qpos = np.asarray(qpos, dtype=float)
    if times is not None and len(times) > 1:
        wanted = np.arange(times[0], times[-1], 1.0 / fps)
        qpos = qpos[np.searchsorted(times, wanted).clip(0, len(qpos) - 1)]
    data = mujoco.MjData(model)
    camera = camera or default_camera()
    frames = []
    with mujoco.Renderer(model, height, width) as renderer:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            frames.append(renderer.render().copy())
    return frames


def render_trace(model: mujoco.MjModel, trace, fps: int = FPS, **kwargs) -> list[np.ndarray]:
    """Frames of a :class:`~forcelab.sim.Trace`, at ``fps``."""
    return render_qpos(model, trace.qpos, trace.time, fps=fps, **kwargs)


def show(frames, fps: int = FPS) -> None:
    """Show the frames as a video in the notebook."""
    import mediapy

    mediapy.show_video(frames, fps=fps)


def save(frames, path, fps: int = FPS) -> None:
    """Write the frames to an mp4 (needs an ``ffmpeg`` program on PATH)."""
    import mediapy

    mediapy.write_video(str(path), frames, fps=fps)
