# A planar point mass (double integrator), integrated exactly: the fastest robot, for tests and
# examples (specs/point_mass_reach.stl). Frame: x east, y north, metres.
name: point_mass
description: >-
  A unit point mass pushed by a bounded acceleration: reach the goal disc on the east side around
  a disc obstacle and stay there.
system: point_mass
dt: 0.25
substeps: 1        # exact zero-order-hold integration; there is nothing to substep
state: [px, py, vx, vy]
controls:
  ax: {low: -1.0, high: 1.0}
  ay: {low: -1.0, high: 1.0}
# At rest anywhere in [-1.6, -1.2] x [-0.4, 0.4].
init: {}
signals:
  p: {state: [px, py]}
  v: {state: [vx, vy]}
# Must match specs/point_mass_reach.stl. Bang-bang along x covers 2.8 m and stops within 3.4 s.
scene:
  arena: {lo: [-2.0, -1.5], hi: [2.0, 1.5]}
  regions:
    obs:  {center: [0.0, 0.0], radius: 0.4}
    goal: {center: [1.2, 0.0], radius: 0.3}
train:
  run_steps: 20
