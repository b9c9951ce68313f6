"""Planar scenes for ground robots: regions read from a descriptor, and a top-down render.

A descriptor's ``scene`` names an ``arena`` and a mapping of ``regions``; each region is a box
``{lo: [x, y], hi: [x, y]}`` or a disc ``{center: [x, y], radius: r}``. Regions are sets of
points for the robot's *reference point* (for the Create 2 the midpoint of the wheel axle), not
of whole bodies: a keep-out disc that must clear the body is given inflated by the body radius.

The render is PyBullet's software rasteriser (``ER_TINY_RENDERER``, works in DIRECT mode) seen
from straight above (a narrow perspective from far away: nearly orthographic). Regions become
thin visual-only slabs that exist only while the picture is taken; they are made translucent by
rendering the scene with and without them and blending the two images (the tiny renderer
itself ignores alpha).
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p

from stlctl.robots.descriptor import DescriptorError

# Region colours by keyword (RGB, 0..1); anything else cycles through _PALETTE.
_COLOURS = {"hospital": (0.20, 0.45, 0.95), "fire": (0.95, 0.25, 0.15), "hydrant": (0.10, 0.75, 0.85),
            "station": (0.95, 0.60, 0.10), "goal": (0.15, 0.75, 0.25), "obs": (0.35, 0.35, 0.35)}
_PALETTE = ((0.60, 0.30, 0.80), (0.90, 0.80, 0.10), (0.30, 0.60, 0.60), (0.80, 0.40, 0.60))


@dataclass(frozen=True)
class Region:
    """An axis-aligned box (``lo``, ``hi``) or a ball (``center``, ``radius``) in the plane."""

    name: str
    kind: str
    lo: tuple[float, ...] = ()
    hi: tuple[float, ...] = ()
    center: tuple[float, ...] = ()
    radius: float = 0.0

    def margin(self, pts: np.ndarray) -> np.ndarray:
        """Signed depth of points ``(..., 2)`` inside: box = min over faces, ball = r - |p - c|."""
        pts = np.asarray(pts, dtype=np.float64)[..., :2]
        if self.kind == "box":
            lo, hi = np.asarray(self.lo[:2]), np.asarray(self.hi[:2])
            return np.minimum(pts - lo, hi - pts).min(axis=-1)
        return self.radius - np.linalg.norm(pts - np.asarray(self.center[:2]), axis=-1)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A point drawn uniformly from the region (area-uniform for a disc)."""
        if self.kind == "box":
            return rng.uniform(self.lo[:2], self.hi[:2])
        r = self.radius * np.sqrt(rng.uniform())
        a = rng.uniform(-np.pi, np.pi)
        return np.asarray(self.center[:2]) + r * np.array([np.cos(a), np.sin(a)])


def _vec2(path: Path, key: str, value: Any) -> tuple[float, float]:
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise DescriptorError(path, key, f"expected [x, y] (2 numbers), got {value!r}")
    return float(value[0]), float(value[1])


def parse_region(path: Path, key: str, name: str, spec: Any) -> Region:
    """``{lo, hi}`` -> box, ``{center, radius}`` -> ball; errors name ``key``."""
    if isinstance(spec, dict) and set(spec) == {"lo", "hi"}:
        lo, hi = _vec2(path, f"{key}.lo", spec["lo"]), _vec2(path, f"{key}.hi", spec["hi"])
        for i in range(2):
            if lo[i] >= hi[i]:
                raise DescriptorError(path, f"{key}.lo[{i}]", f"lo must be < hi ({lo[i]} >= {hi[i]})")
        return Region(name, "box", lo=lo, hi=hi)
    if isinstance(spec, dict) and set(spec) == {"center", "radius"}:
        r = spec["radius"]
        if not isinstance(r, (int, float)) or isinstance(r, bool) or r <= 0:
            raise DescriptorError(path, f"{key}.radius", f"expected a positive number, got {r!r}")
        return Region(name, "ball", center=_vec2(path, f"{key}.center", spec["center"]), radius=float(r))
    raise DescriptorError(path, key,
                          "expected a box {lo: [x, y], hi: [x, y]} or a disc {center: [x, y], radius: r}")


def scene_regions(robot: Any) -> tuple[Region | None, dict[str, Region]]:
    """The descriptor's ``scene.arena`` (or None) and ``scene.regions`` as :class:`Region` objects."""
    scene = robot.scene or {}
    unknown = sorted(set(scene) - {"arena", "regions"}, key=str)
    if unknown:  # a misspelt `region:` would leave the scene without its regions, silently
        raise DescriptorError(robot.path, f"scene.{unknown[0]}", "unknown scene key (known: arena, regions)")
    arena = parse_region(robot.path, "scene.arena", "arena", scene["arena"]) if "arena" in scene else None
    if arena is not None and arena.kind != "box":
        raise DescriptorError(robot.path, "scene.arena", "the arena must be a box {lo, hi}")
    raw = scene.get("regions", {}) or {}
    if not isinstance(raw, dict):
        raise DescriptorError(robot.path, "scene.regions", "expected a mapping name -> region")
    regions = {str(n): parse_region(robot.path, f"scene.regions.{n}", str(n), s) for n, s in raw.items()}
    return arena, regions


def write_png(path: Path, rgb: np.ndarray) -> Path:
    """Write an ``(H, W, 3)`` uint8 image as PNG, atomically (temp file + rename)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + row.tobytes() for row in np.ascontiguousarray(rgb, dtype=np.uint8))

    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    data = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path


def _colour(name: str, i: int) -> tuple[float, float, float]:
    for key, rgb in sorted(_COLOURS.items(), key=lambda kv: -len(kv[0])):  # "fire_station" is a station
        if key in name.lower():
            return rgb
    return _PALETTE[i % len(_PALETTE)]


def _slab(pb: Any, shape: int, pos: tuple[float, float, float], rgb: tuple[float, ...], **kw: Any) -> int:
    vis = pb.createVisualShape(shape, rgbaColor=[*rgb, 1.0], **kw)
    # Slabs lie between the ground (z = 0) and the robots' bodies (bottom 0.017 m up).
    return pb.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                              basePosition=pos)


def render_topdown(pb: Any, path: Path, arena: Region | None, regions: list[Any], extent: tuple[float, ...],
                   width: int = 960, height: int = 720, alpha: float = 0.45) -> Path:
    """Top-down PNG of the bodies in client ``pb`` with ``regions`` drawn translucent.

    ``extent = (xmin, ymin, xmax, ymax)`` is the ground rectangle to show (widened to the image's
    aspect ratio). ``regions`` are objects with ``.kind`` ("box": ``.lo/.hi``; "ball":
    ``.center/.radius``; 2-D or 3-D, only x and y are used) and ``.name``.
    """
    x0, y0, x1, y1 = extent
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half_w, half_h = (x1 - x0) / 2, (y1 - y0) / 2
    if half_w / half_h < width / height:
        half_w = half_h * width / height
    else:
        half_h = half_w * height / width
    floor = [_slab(pb, p.GEOM_BOX, (cx, cy, 0.0002), (0.97, 0.97, 0.95),
                   halfExtents=[half_w * 1.05, half_h * 1.05, 0.0001])]
    if arena is not None:  # a dark frame just outside the arena box
        t = 0.02 * max(half_w, half_h)
        (ax0, ay0), (ax1, ay1) = arena.lo[:2], arena.hi[:2]
        for pos, he in (((ax0 - t / 2, (ay0 + ay1) / 2), (t / 2, (ay1 - ay0) / 2 + t)),
                        ((ax1 + t / 2, (ay0 + ay1) / 2), (t / 2, (ay1 - ay0) / 2 + t)),
                        (((ax0 + ax1) / 2, ay0 - t / 2), ((ax1 - ax0) / 2 + t, t / 2)),
                        (((ax0 + ax1) / 2, ay1 + t / 2), ((ax1 - ax0) / 2 + t, t / 2))):
            floor.append(_slab(pb, p.GEOM_BOX, (*pos, 0.0005), (0.2, 0.2, 0.2), halfExtents=[*he, 0.0001]))
    # The tiny renderer draws nothing through an orthographic matrix, so look from far above
    # with a narrow field of view instead: bodies 0.1 m tall shift by 0.1 / eye_z = 0.2 %.
    eye_z = 50.0
    view = pb.computeViewMatrix([cx, cy, eye_z], [cx, cy, 0.0], [0.0, 1.0, 0.0])
    fov = math.degrees(2 * math.atan(half_h / eye_z))
    proj = pb.computeProjectionMatrixFOV(fov, half_w / half_h, eye_z - 1.0, eye_z + 1.0)

    def shot() -> np.ndarray:
        img = pb.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0)[2]
        return np.asarray(img, dtype=np.uint8).reshape(height, width, 4)[..., :3].astype(np.float64)

    bodies = list(floor)
    try:
        plain = shot()
        for i, reg in enumerate(regions or []):
            # Stack slabs a little apart in z so overlapping regions do not flicker.
            z, rgb = 0.0008 + 0.0003 * (i % 8), _colour(str(getattr(reg, "name", "")), i)
            if reg.kind == "box":
                lo, hi = np.asarray(reg.lo[:2], float), np.asarray(reg.hi[:2], float)
                bodies.append(_slab(pb, p.GEOM_BOX, (*((lo + hi) / 2), z), rgb,
                                    halfExtents=[*((hi - lo) / 2), 0.0001]))
            else:
                bodies.append(_slab(pb, p.GEOM_CYLINDER, (*np.asarray(reg.center[:2], float), z), rgb,
                                    radius=float(reg.radius), length=0.0002))
        image = (1 - alpha) * plain + alpha * shot() if regions else plain
    finally:
        for b in bodies:
            pb.removeBody(b)
    return write_png(path, np.clip(np.rint(image), 0, 255).astype(np.uint8))
