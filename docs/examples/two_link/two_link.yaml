# A planar two-link arm whose dynamics live in two_link.py next to this file (not in stlctl).
# "two_link:TwoLinkArm" = module two_link, class TwoLinkArm; this file's directory is searched
# first, so no installation is needed. See docs/robots.md, "Bring your own robot".
name: two_link
description: >-
  A planar two-link arm with torque-driven joints (user code, RK4): swing the tip around an
  obstacle into the goal disc.
system: "two_link:TwoLinkArm"
dt: 0.1
substeps: 10                       # RK4 steps per control period
state: [q1, q2, dq1, dq2]          # joint angles (rad), then joint velocities (rad/s)
controls:
  tau1: {low: -2.0, high: 2.0}     # N m
  tau2: {low: -2.0, high: 2.0}
init:                              # at rest, shoulder near 0 rad, elbow bent 0.3-0.6 rad
  low:  [-0.2, 0.3, 0.0, 0.0]
  high: [ 0.2, 0.6, 0.0, 0.0]
params: {l1: 0.5, l2: 0.4, m1: 1.0, m2: 0.8, damping: 2.0}
signals:
  tip: {map: tip}                  # provided by TwoLinkArm.signal_maps (torch forward kinematics)
  q:   {state: [q1, q2]}
  dq:  {slice: [2, 4]}
train:
  run_steps: 35
