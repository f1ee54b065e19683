"""Pictures of a simulated run, rendered by MuJoCo's own offscreen renderer from the scene it
simulated: a still of the hand holding the object, and the run as an animated WebP (Pillow)
that a browser plays offline. Headless, through EGL (``MUJOCO_GL=egl``, which the engine
sets before MuJoCo is loaded unless the environment chose another backend).

The camera looks from above and to the side at the point midway between the palm and the
object, far enough for the object and the fingers around it (:func:`view`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np


#: the colour behind the scene (RGB)
BACKGROUND = (236, 238, 242)


class RenderUnavailable(RuntimeError):
    """No OpenGL context could be made (no EGL on this machine): the run has no pictures."""


def view(object_pos: np.ndarray, palm_pos: np.ndarray, object_radius: float,
         finger_reach: float) -> tuple[np.ndarray, float]:
    """Where the camera looks (midway between the palm and the object's mean position) and
    from how far (m): the object and the fingers around it fill the picture."""
    centre = 0.5 * (np.asarray(object_pos, float).mean(axis=0) + np.asarray(palm_pos, float))
    travel = float(np.ptp(np.asarray(object_pos, float), axis=0).max(initial=0.0))
    return centre, 1.6 * (object_radius + finger_reach) + travel


def frames(scene: Any, q: np.ndarray, object_pos: np.ndarray, object_quat: np.ndarray,
           lookat: np.ndarray, distance: float, size: tuple[int, int] = (320, 240),
           azimuth: float = 135.0, elevation: float = -25.0) -> list[np.ndarray]:
    """RGB images (height, width, 3) of the scene at each recorded state: hand coordinates
    q (K, nq), the object's pose (K, 3), (K, 4 x, y, z, w); the camera at ``distance`` (m)
    from ``lookat`` (world). The scene's own state is put back afterwards."""
    import mujoco

    width, height = size
    model, data = scene.model, scene.data
    keep_q, keep_v = data.qpos.copy(), data.qvel.copy()
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # no GL context: the backend's own words
        raise RenderUnavailable(f"{type(exc).__name__}: {str(exc).splitlines()[0]}") from exc
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = np.asarray(lookat, float)
    cam.distance = float(distance)
    cam.azimuth, cam.elevation = azimuth, elevation
    out = []
    try:
        for qk, pk, ok in zip(np.asarray(q, float), object_pos, object_quat):
            scene.set_hand(qk)
            scene.set_object(np.asarray(pk, float), np.asarray(ok, float))
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            image = renderer.render().copy()
            # nothing drawn there (a scene without a skybox renders black): a light ground,
            # on which the dark links read
            image[(image == 0).all(axis=-1)] = BACKGROUND
            out.append(image)
    finally:
        renderer.close()
        data.qpos[:], data.qvel[:] = keep_q, keep_v
        mujoco.mj_forward(model, data)
    return out


def write_still(path: Path, image: np.ndarray) -> Path:
    from PIL import Image

    Image.fromarray(image).save(path, format="PNG", optimize=True)
    return path


def write_animation(path: Path, images: Sequence[np.ndarray], seconds: float) -> Path:
    """An animated WebP of ``images`` played over ``seconds`` (each frame the same time),
    looping; lossy at a quality that keeps the fingers sharp."""
    from PIL import Image

    ms = max(20, int(round(1000.0 * seconds / max(len(images), 1))))
    first, *rest = [Image.fromarray(im) for im in images]
    first.save(path, format="WEBP", save_all=True, append_images=rest, duration=ms, loop=0,
               quality=80, method=4)
    return path


def sample(t: np.ndarray, count: int) -> np.ndarray:
    """``count`` indices of the record's times (T,), evenly spread in time, first and last
    included."""
    want = np.linspace(float(t[0]), float(t[-1]), max(2, int(count)))
    return np.unique(np.clip(np.searchsorted(t, want), 0, len(t) - 1))


def keyframe_strip(hand: Any, base_p: np.ndarray, base_q: np.ndarray, obj: Any,
                   table: Any, q: np.ndarray, object_pos: np.ndarray,
                   object_quat: np.ndarray, size: tuple[int, int] = (240, 200),
                   columns: int = 6) -> np.ndarray:
    """The hand at its keyframes (q (K, nq), the object's poses (K, ...)) rendered as the
    simulation would show them, in one image: rows of ``columns`` keyframes, in order."""
    import mujoco

    from stages.lib.physics.scene import Scene, SceneSettings, build_scene

    # the scene's dynamics settings do not show in a picture: a neutral set
    settings = SceneSettings(timestep=1e-3, impratio=1.0, noslip_iterations=0,
                             solref=(0.005, 1.0), solimp=(0.95, 0.99, 0.001, 0.5, 2.0),
                             armature=0.0, damping=0.0)
    spec = build_scene(hand, base_p, base_q, obj.shape, obj.mass, obj.inertia, 1.0,
                       np.zeros(3), table, object_pos[0], object_quat[0], settings,
                       name="keyframes")
    scene = Scene.compile(spec, hand)
    mujoco.mj_forward(scene.model, scene.data)
    reach = max(float(np.sum(f.lengths)) + float(f.tip_radius) for f in hand.fingers)
    lookat, distance = view(object_pos, base_p, obj.shape.bounding_radius(), reach)
    images = frames(scene, q, object_pos, object_quat, lookat, distance, size)
    return tile(images, columns)


def tile(images: Sequence[np.ndarray], columns: int) -> np.ndarray:
    """Images of one size in rows of ``columns`` (the last row filled with the background)."""
    h, w, _ = images[0].shape
    rows = -(-len(images) // columns)
    out = np.empty((rows * h, min(columns, len(images)) * w, 3), np.uint8)
    out[...] = BACKGROUND
    for k, im in enumerate(images):
        r, c = divmod(k, columns)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = im
    return out
