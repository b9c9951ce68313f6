"""Forward kinematics of a URDF chain in numpy (the exported runtime's ``_fk.py``; numpy only).

The chain is stlctl's :meth:`stlctl.robots.urdf.Kinematics.steps` as arrays: per step a fixed
rotation ``rot`` and translation ``xyz`` before the joint's motion, the joint ``kind`` (0 none,
1 revolute, 2 prismatic), its unit ``axis``, the state ``index`` of its value (or -1 and the
``held`` value), and ``off``, the point's offset in the last link's frame. Same products as the
torch version, in float64, on a batch of states ``X (B, n)`` -> ``(B, 3)``.
"""

from __future__ import annotations

import numpy as np


def chain(c: dict[str, np.ndarray], X: np.ndarray) -> np.ndarray:
    B = X.shape[0]
    rot, pos = np.broadcast_to(np.eye(3), (B, 3, 3)), np.zeros((B, 3))
    for i in range(len(c["kind"])):
        pos = pos + rot @ c["xyz"][i]
        rot = rot @ c["rot"][i]
        if c["kind"][i] == 0:
            continue
        q = X[:, int(c["index"][i])] if c["index"][i] >= 0 else np.full(B, float(c["held"][i]))
        a = c["axis"][i]
        if c["kind"][i] == 2:                           # prismatic: along the axis
            pos = pos + (rot @ a) * q[:, None]
            continue
        skew = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        cq, sq = np.cos(q)[:, None, None], np.sin(q)[:, None, None]
        rot = rot @ (cq * np.eye(3) + sq * skew + (1.0 - cq) * np.outer(a, a))   # Rodrigues
    return pos + rot @ c["off"]
