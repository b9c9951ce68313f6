"""The scene around a fixed-base arm: boxes and balls from a descriptor, built in PyBullet and drawn.

A descriptor's ``scene`` (world frame, metres)::

    scene:
      boxes: [{name: table, center: [0.6, 0, -0.02], size: [0.8, 1.2, 0.04]}]
      balls: [{name: obs, center: [0.6, 0.0, 0.1], radius: 0.08}]
      floor: -0.93          # a floor plane drawn at this height (default: none)
      arm_contacts: false   # true: the arm collides with boxes and balls (default false)
      camera: {target: [x, y, z], distance: 2.2, yaw: 125, pitch: -25}

Every box and ball may also say ``rgba: [r, g, b, a]`` and ``collide: false`` (drawn only, never
collidable: a table leg, the outline of a virtual wall). By default the arm passes through
everything: safety is the spec's job, and contact impulses would make the transitions non-smooth
for the learner. The spec usually constrains one point of the arm, so other links may pass
through the table or a ball on a run the spec calls safe; ``arm_contacts: true`` lets PyBullet
resolve those contacts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb

SCENE_KEYS = ("boxes", "balls", "floor", "arm_contacts", "camera")
BOX_RGBA, BALL_RGBA = [0.55, 0.40, 0.25, 1.0], [0.9, 0.55, 0.1, 1.0]
REGION_RGBA = ([0.1, 0.7, 0.2, 0.4], [0.1, 0.3, 0.9, 0.4], [0.9, 0.1, 0.1, 0.4], [0.8, 0.7, 0.1, 0.4])
CAMERA = {"distance": 2.2, "yaw": 125.0, "pitch": -25.0}


def _vec(err: Any, key: str, value: Any, n: int, positive: bool = False) -> list[float]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise err(key, f"expected a list of {n} numbers, got {value!r}")
    if positive and min(value) <= 0:
        raise err(key, f"expected {n} numbers > 0, got {value!r}")
    return [float(v) for v in value]


def _num(err: Any, key: str, value: Any, positive: bool = False) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or (positive and value <= 0):
        raise err(key, f"expected a number{' > 0' if positive else ''}, got {value!r}")
    return float(value)


def check_scene(scene: dict[str, Any], err: Any) -> None:
    """Validate an arm scene; ``err(key, message)`` builds the DescriptorError to raise."""
    unknown = sorted(set(scene) - set(SCENE_KEYS), key=str)
    if unknown:
        raise err(f"scene.{unknown[0]}", f"unknown scene key (known: {', '.join(SCENE_KEYS)})")
    for kind, size_key in (("boxes", "size"), ("balls", "radius")):
        items = scene.get(kind, [])
        if not isinstance(items, list):
            raise err(f"scene.{kind}", "expected a list")
        for i, item in enumerate(items):
            key = f"scene.{kind}[{i}]"
            if not isinstance(item, dict) or "center" not in item or size_key not in item:
                raise err(key, f"expected {{name, center: [x, y, z], {size_key}: ...}}")
            extra = sorted(set(item) - {"name", "center", size_key, "rgba", "collide"}, key=str)
            if extra:
                raise err(f"{key}.{extra[0]}", f"unknown key (known: name, center, {size_key}, rgba, collide)")
            _vec(err, f"{key}.center", item["center"], 3)
            if kind == "boxes":
                _vec(err, f"{key}.size", item["size"], 3, positive=True)
            else:
                _num(err, f"{key}.radius", item["radius"], positive=True)
            if "rgba" in item:
                _vec(err, f"{key}.rgba", item["rgba"], 4)
            if not isinstance(item.get("collide", True), bool):
                raise err(f"{key}.collide", f"expected true or false, got {item['collide']!r}")
    if "floor" in scene:
        _num(err, "scene.floor", scene["floor"])
    if not isinstance(scene.get("arm_contacts", False), bool):
        raise err("scene.arm_contacts", "expected true or false")
    cam = scene.get("camera", {})
    if not isinstance(cam, dict):
        raise err("scene.camera", "expected {target: [x, y, z], distance, yaw, pitch}")
    unknown = sorted(set(cam) - {"target", *CAMERA}, key=str)
    if unknown:
        raise err(f"scene.camera.{unknown[0]}", "unknown key (known: target, distance, yaw, pitch)")
    if "target" in cam:
        _vec(err, "scene.camera.target", cam["target"], 3)
    for name in CAMERA:  # checked here: a text would fail only when drawing, inside PyBullet
        if name in cam:
            _num(err, f"scene.camera.{name}", cam[name], positive=name == "distance")


def visual_body(client: Any, shape: int, pos: Any, rgba: list[float], collide: bool, **size: Any) -> int:
    """A static body (mass 0) with a visual shape and, if ``collide``, a collision shape."""
    vis = client.createVisualShape(shape, rgbaColor=rgba, **size)
    col = client.createCollisionShape(shape, **size) if collide else -1
    return client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                  basePosition=[float(v) for v in pos])


def build_scene(client: Any, arm: int, scene: dict[str, Any]) -> list[int]:
    """Create the scene's bodies; unless ``arm_contacts``, the arm never touches them."""
    bodies, colliding = [], []
    for box in scene.get("boxes", []):
        collide = box.get("collide", True)
        half = [float(v) / 2 for v in box["size"]]
        body = visual_body(client, pb.GEOM_BOX, box["center"], list(box.get("rgba", BOX_RGBA)), collide,
                           halfExtents=half)
        (colliding if collide else bodies).append(body)
    for ball in scene.get("balls", []):
        collide = ball.get("collide", True)
        body = visual_body(client, pb.GEOM_SPHERE, ball["center"], list(ball.get("rgba", BALL_RGBA)), collide,
                           radius=float(ball["radius"]))
        (colliding if collide else bodies).append(body)
    if "floor" in scene:  # drawn only
        bodies.append(visual_body(client, pb.GEOM_BOX, [0.5, 0.0, float(scene["floor"]) - 0.005],
                                  [0.85, 0.85, 0.85, 1], False, halfExtents=[2.0, 2.0, 0.005]))
    if not scene.get("arm_contacts", False):
        for body in colliding:
            for link in range(-1, client.getNumJoints(arm)):
                client.setCollisionFilterPair(arm, body, link, -1, 0)
    return bodies + colliding


def camera_target(scene: dict[str, Any], points: Any = ()) -> tuple[list[float], float]:
    """The camera's target and distance: as the scene gives them, else framing the box and ball
    centres and ``points`` (the arm's link origins: a descriptor without a scene, or a long arm, is
    still in the picture)."""
    cam = scene.get("camera", {})
    if "target" in cam:
        return [float(v) for v in cam["target"]], float(cam.get("distance", CAMERA["distance"]))
    centres = [item["center"] for kind in ("boxes", "balls") for item in scene.get(kind, [])] + list(points)
    if not centres:
        return [0.4, 0.0, 0.3], float(cam.get("distance", CAMERA["distance"]))
    pts = np.asarray(centres, dtype=float)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    far = max(CAMERA["distance"], 1.5 * float(np.linalg.norm(hi - lo)))
    return ((lo + hi) / 2).tolist(), float(cam.get("distance", far))


def render_scene(client: Any, scene: dict[str, Any], path: Path, regions: list[Any] | None,
                 width: int, height: int, points: Any = ()) -> Path:
    """PNG through TinyRenderer; spec regions are drawn as temporary visual-only bodies.

    Region bodies get alpha 0.4, which TinyRenderer (the only renderer in DIRECT mode) draws
    opaque; balls are 2 mm larger so a region that coincides with a scene ball does not z-fight.
    They are removed again before returning.
    """
    import matplotlib.image

    temp = []
    try:
        for i, reg in enumerate(regions or []):
            rgba = REGION_RGBA[i % len(REGION_RGBA)]
            if reg.kind == "box" and len(reg.lo) == 3:
                lo, hi = np.asarray(reg.lo, dtype=float), np.asarray(reg.hi, dtype=float)
                temp.append(visual_body(client, pb.GEOM_BOX, (lo + hi) / 2, rgba, False,
                                        halfExtents=((hi - lo) / 2).tolist()))
            elif reg.kind == "ball" and len(reg.center) == 3:
                temp.append(visual_body(client, pb.GEOM_SPHERE, reg.center, rgba, False,
                                        radius=float(reg.radius) + 0.002))
        cam = {**CAMERA, **scene.get("camera", {})}
        target, distance = camera_target(scene, points)
        view = client.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=target, distance=distance, yaw=float(cam["yaw"]),
            pitch=float(cam["pitch"]), roll=0.0, upAxisIndex=2)
        proj = client.computeProjectionMatrixFOV(fov=50.0, aspect=width / height, nearVal=0.05, farVal=8.0)
        img = client.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER)
        rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))[..., :3]
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        matplotlib.image.imsave(path, rgb)
        return path
    finally:
        for body in temp:
            client.removeBody(body)
