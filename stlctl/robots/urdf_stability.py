"""Warnings for ``system: urdf`` arms whose joint damping the physics substep cannot integrate.

PyBullet applies joint damping explicitly: over one substep ``h`` a joint's velocity is multiplied by
about ``1 - h * d / I`` (``d`` its damping, ``I`` its effective inertia), which stops decaying (the
sign flips every substep and the amplitude grows) once ``h * d / I >= 2``. Nothing in PyBullet says
so; the joint just spins up to its velocity cap while training (xArm6's 1e-4 kg*m^2 wrist with
damping 0.5 at h = 3.3 ms reached +-100 rad/s). This module finds such joints before a run starts.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# Explicit damping diverges at h * d / I = 2; we warn from 2 / SAFETY_FACTOR = 1.6 on. The inertia is
# taken at one posture (the centre of the init box), and away from it a joint's effective inertia
# is lower: over 300 random postures within the joint limits, the critical wrists of the shipped
# arms (iiwa joint 7, Baxter left_w2) reached ratios 7% above their value at the init centre, and
# proximal joints vary by up to 5x (they are orders of magnitude from the limit). A 25% margin
# covers that variation without flagging Baxter (ratio 1.02, designed for a factor of about 2 in
# its descriptor: in (1, 2) the damping over-corrects within a substep but still decays).
SAFETY_FACTOR = 1.25
LIMIT = 2.0 / SAFETY_FACTOR
# kg*m^2 (kg for a prismatic joint): below, the URDF gave the joint's subtree no inertia about its axis
# (all-zero <inertia> with the mass on the axis); PyBullet then never moves it (u = 0.5 N*m for 1 s: 0 rad)
MIN_INERTIA = 1e-9


def effective_inertia(mass_matrix: np.ndarray) -> np.ndarray:
    """Per joint ``1 / (M^-1)_jj``: the inertia a torque on that joint alone feels when the other
    controlled joints are free to move (they are, under torque control). It is at most the diagonal
    ``M_jj`` (the inertia with the other joints locked), so it never hides an unstable joint that the
    diagonal would show."""
    try:
        inv_diag = np.diag(np.linalg.inv(mass_matrix))
    except np.linalg.LinAlgError:  # a massless chain: the diagonal is the best there is
        return np.maximum(np.diag(mass_matrix), 1e-12)
    return 1.0 / np.maximum(inv_diag, 1e-12)


def _round_down(x: float) -> float:
    """``x`` cut (not rounded) to 2 significant digits, so the value printed is still stable."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.floor(x / scale) * scale


def damping_warnings(robot: Any) -> list[str]:
    """Human-readable warnings, one per controlled joint of a ``system: urdf`` descriptor whose
    damping ``d`` and effective inertia ``I`` (at the centre of the init box) give
    ``d * h / I >= LIMIT`` for the physics substep ``h = dt / substeps``, and one per joint with no
    inertia at all (``I <= MIN_INERTIA``, which PyBullet never moves). Empty for stable arms, for
    ``control: velocity`` and for every other system. Each names the descriptor, so the caller only
    adds ``warning:``."""
    if robot.system != "urdf" or robot.extra["control"] == "velocity":
        # Velocity motors are a constraint PyBullet solves implicitly after the explicit forces: it
        # sets the joint's velocity to its target each substep (the 50-substep xArm6 that diverges
        # under torque stays within its +-2 rad/s targets in velocity mode).
        return []
    arm = robot.make_system()
    try:
        n = arm.n
        x0 = (np.asarray(robot.init["low"], dtype=np.float64) + np.asarray(robot.init["high"], dtype=np.float64)) / 2
        arm.reset(x0)
        inertia = effective_inertia(arm.mass_matrix(x0[:n]))
        damping, h, dt = np.asarray(arm.damping, dtype=np.float64), float(arm.h), float(arm.dt)
    finally:
        arm.close()
    from stlctl.robots.descriptor import MAX_SUBSTEPS  # here: descriptor imports the systems

    model, names = robot.extra["model"], robot.extra["joints"]
    found = []
    for name, d, inert in zip(names, damping, inertia, strict=True):
        if inert <= MIN_INERTIA:  # PyBullet leaves such a joint where it is, whatever the torque
            shown = f"{inert:.3g}" if inert > 1e-12 else "0"  # effective_inertia's floor for a singular matrix
            found.append(f"{robot.path}: joint {name}: its effective inertia is {shown} at the centre of the init "
                         "box: PyBullet does not move a joint without inertia, whatever the control; "
                         "give its link a nonzero <inertia> or a mass off the joint axis in the URDF")
            continue
        if d <= 0 or d * h / inert < LIMIT:
            continue
        prismatic = model.joint(name).kind == "prismatic"
        d_unit, i_unit = ("N*s/m", "kg") if prismatic else ("N*m*s/rad", "kg*m^2")
        # smallest substeps with d * (dt / s) / I < LIMIT, and the largest damping stable at this h
        substeps = math.floor(d * dt / (inert * LIMIT)) + 1
        more = (f"substeps: {substeps} or more" if substeps <= MAX_SUBSTEPS  # a huge damping: not 300 digits
                else f"substeps: {float(substeps):.3g} or more (over the {MAX_SUBSTEPS} allowed)")
        d_max = _round_down(LIMIT * inert / h)
        found.append(f"{robot.path}: joint {name}: damping {d:.4g} {d_unit} on an effective inertia of "
                     f"{inert:.3g} {i_unit} needs a physics substep h < 2*I/d = {1e3 * 2 * inert / d:.3g} ms "
                     f"(PyBullet applies joint damping explicitly), but h = dt / substeps = {1e3 * h:.3g} ms: "
                     f"its velocity can blow up; use {more}, or joint_damping: {d_max:.2g} "
                     f"or less (both with a safety factor of {SAFETY_FACTOR})")
    return found
