"""Pictures of a simulation: PyBullet's offscreen renderer (TinyRenderer, no display needed).

:func:`render_frames` draws the scene as the simulator holds it: the scanned surface (the whole
body for a body scene, not only its collision patch; TinyRenderer draws the collision shapes of
bodies without a visual shape too, so the table and the probe's rig appear as they collide), the probe (on its rig or arm)
where the last reading left it, the contact point (a red ball) and the true outward normal there
(a green rod, 30 cm, so that it shows above the probe sitting on the point), and writes one PNG per camera: ``<tag>_close.png`` (the probe on the skin)
and ``<tag>_wide.png`` (the whole scene). The decorations are visual-only bodies: they have no
collision shape and do not touch the physics.
"""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np

from sim.errors import SimError

#: Image size of a frame, pixels.
WIDTH, HEIGHT = 960, 720


def _decorate(sim) -> list[int]:
    """Add the visual-only surface, contact point and normal to the simulator's client."""
    c = sim.client
    scene = sim.scene
    ids = []
    mesh = scene.surface_mesh
    skin = (0.93, 0.76, 0.65, 1.0) if scene.name == "body" else (0.75, 0.75, 0.7, 1.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "surface.obj")
        mesh.export(path)
        vis = c.createVisualShape(c.GEOM_MESH, fileName=path, rgbaColor=skin)
        ids.append(c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=vis, baseCollisionShapeIndex=-1))
    p = scene.contact_point_m
    n = scene.true_normal()
    ball = c.createVisualShape(c.GEOM_SPHERE, radius=0.008, rgbaColor=(0.9, 0.1, 0.1, 1.0))
    ids.append(c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=ball, baseCollisionShapeIndex=-1, basePosition=p.tolist()))
    length = 0.30  # long enough to show above the probe, which sits on the point
    rod = c.createVisualShape(c.GEOM_CYLINDER, radius=0.002, length=length, rgbaColor=(0.1, 0.8, 0.2, 1.0))
    # A cylinder's axis is its local z: turn z onto the normal.
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, n)
    angle = math.atan2(float(np.linalg.norm(axis)), float(z @ n))
    quat = c.getQuaternionFromAxisAngle((axis / np.linalg.norm(axis)).tolist() if np.linalg.norm(axis) > 1e-12 else [1.0, 0.0, 0.0], angle)
    ids.append(c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=rod, baseCollisionShapeIndex=-1, basePosition=(p + n * length / 2).tolist(), baseOrientation=quat))
    return ids


def _eye_distance(client, target: np.ndarray, view: dict, yaw: float, point: np.ndarray) -> float:
    """Horizontal distance from the camera of ``view`` turned to ``yaw`` to ``point``, metres."""
    m = np.asarray(client.computeViewMatrixFromYawPitchRoll(target.tolist(), view["distance"], yaw, view["pitch"], 0.0, 2)).reshape(4, 4).T
    eye = -m[:3, :3].T @ m[:3, 3]  # the view matrix is world-to-camera: its inverse's translation
    return float(np.linalg.norm((eye - np.asarray(point))[:2]))


def render_frames(sim, directory: str, tag: str = "frame") -> list[str]:
    """Write the scene's close and wide pictures as PNGs in ``directory``; returns their paths.

    Args:
        sim: a :class:`~sim.simulator.ProbeSimulator` or :class:`~sim.robot.ArmSimulator`,
            typically right after a :meth:`measure` (the probe then rests on the surface).
        directory: where the PNGs go (created if missing).
        tag: file name prefix.

    Raises:
        SimError: the directory cannot be written.
    """
    import cv2

    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as exc:
        raise SimError(f"--render {directory!r}: cannot create it ({exc.strerror})") from None
    c = sim.client
    ids = _decorate(sim)
    p = sim.scene.contact_point_m
    body = sim.scene.name == "body"
    views = {
        "close": dict(distance=0.6, yaw=35.0, pitch=-20.0),
        "wide": dict(distance=2.2 if body else 1.3, yaw=25.0, pitch=-35.0),
    }
    base = getattr(sim, "base_position", None)
    if base is not None:
        # An arm's base may stand on either side of the point: look at the probe from the side
        # away from it, so that the arm's links are not between the camera and the probe.
        v = views["close"]
        views["close"] = dict(v, yaw=max((v["yaw"] + k * 90.0 for k in range(4)), key=lambda yaw: _eye_distance(c, p, v, yaw, base)))
    paths = []
    try:
        for name, v in views.items():
            target = p if name == "close" else (p + np.array([0.0, -0.25, 0.0]) if not body else np.array([0.0, -0.2, 0.2]))
            view = c.computeViewMatrixFromYawPitchRoll(target.tolist(), v["distance"], v["yaw"], v["pitch"], 0.0, 2)
            proj = c.computeProjectionMatrixFOV(45.0, WIDTH / HEIGHT, 0.02, 10.0)
            # The light turns with the camera, so that a view from the far side is not in shade.
            turn = math.radians(v["yaw"] - (35.0 if name == "close" else 25.0))
            light = [0.4 * math.cos(turn) + 0.6 * math.sin(turn), 0.4 * math.sin(turn) - 0.6 * math.cos(turn), 1.0]
            _, _, rgba, _, _ = c.getCameraImage(WIDTH, HEIGHT, view, proj, renderer=c.ER_TINY_RENDERER, lightDirection=light, shadow=0)
            img = np.asarray(rgba, dtype=np.uint8).reshape(HEIGHT, WIDTH, 4)[:, :, :3]
            path = os.path.join(directory, f"{tag}_{name}.png")
            if not cv2.imwrite(path, cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
                raise SimError(f"--render {directory!r}: cannot write {path!r}")
            paths.append(path)
    finally:
        for i in ids:
            c.removeBody(i)
    return paths
