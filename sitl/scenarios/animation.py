"""An animated GIF of a run, rendered off-screen with pybullet's software renderer.

The recorded ground truth (pose and joint angles) is posed frame by frame on a fresh plant,
so a reader sees the legs move.
"""
from __future__ import annotations

import numpy as np

from flightstack.lib.rotation import euler_to_quat
from sitl import frames
from sitl.scenarios.metrics import EUL, P, PHI, PSI
from sitl.scenarios.recorder import FlightRecorder


def render_gif(rec: FlightRecorder, path: str, articulation: str = "full", fps: float = 10.0,
               size: tuple[int, int] = (320, 240), max_frames: int = 200) -> str:
    import pybullet
    from PIL import Image

    from sitl.plant import Plant

    t, X = rec.truth.arrays()
    if X.size == 0:
        raise ValueError("nothing recorded to animate")
    step = max(1, int(round((len(t) / max(t[-1] - t[0], 1e-6)) / fps)))
    idx = np.arange(0, len(t), step)[:max_frames]
    plant = Plant(articulation=articulation)
    p = plant.client
    frames_out = []
    w, h = size
    proj = p.computeProjectionMatrixFOV(fov=50, aspect=w / h, nearVal=0.05, farVal=100)
    try:
        for k in idx:
            row = X[k]
            q = euler_to_quat(*row[EUL])
            plant.reset(p_N=row[P], q_NB=q, phi=row[PHI], psi=row[PSI], on_ground=False)
            target = tuple(frames.vec_n_to_w(row[P]))
            view = p.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=target, distance=2.2,
                                                       yaw=30, pitch=-25, roll=0, upAxisIndex=2)
            img = p.getCameraImage(w, h, view, proj, renderer=pybullet.ER_TINY_RENDERER)[2]
            frames_out.append(Image.fromarray(np.reshape(np.asarray(img, dtype=np.uint8), (h, w, 4))[:, :, :3]))
    finally:
        plant.close()
    frames_out[0].save(path, save_all=True, append_images=frames_out[1:], duration=int(1000 / fps), loop=0)
    return path
