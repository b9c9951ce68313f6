# One iRobot Create 2 (differential drive, stlctl/robots/fleet.py with n_robots 1): a small, fast
# reach-avoid problem for tests and examples (specs/reach_avoid.stl). Frame: x east, y north, metres.
name: unicycle
description: >-
  A single Create 2 starts on the west side, drives around a disc obstacle and parks in a goal
  disc on the east side.
system: fleet
dt: "1/3"
substeps: 40       # 120 Hz physics, as robots/firefighting.yaml
state: [px, py, s, c]
controls:
  v:     {low: 0.0, high: 0.75}
  omega: {low: -1.5707963267948966, high: 1.5707963267948966}

# Start anywhere in the start box facing east +-45 deg. The obstacle's keep-out disc begins 1.0 m
# east of the box and the arena's edges are >= 0.4 m away, so every start can go round either side.
init:
  robots:
    - {region: start, heading_deg: [-45, 45]}

signals:
  p: {state: [px, py]}
  heading: {map: fleet_heading, robot: 1}

structure: {sincos: [[2, 3]]}

# The obstacle disc is a keep-out set for the axle midpoint: a 0.33 m post inflated by the body
# radius 0.174. The scripted reference drives 3.5-4.1 m and enters the goal at 4.7-5.7 s of the
# 9 s allowed.
# Must match specs/reach_avoid.stl.
scene:
  arena: {lo: [0.0, 0.0], hi: [5.0, 3.0]}
  regions:
    start: {lo: [0.4, 1.0], hi: [1.0, 2.0]}
    obs:   {center: [2.5, 1.5], radius: 0.5}
    goal:  {center: [4.2, 1.5], radius: 0.4}

params:
  n_robots: 1
  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]
  a1: &a1 [*a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0]
  a2: &a2 [*a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1]
  a3: &a3 [*a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2]
  a4: &a4 [*a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3]
  a5: &a5 [*a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4]
  a6: &a6 [*a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5]
  a7: &a7 [*a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6]
  a8: &a8 [*a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7]
  a9: &a9 [*a8, *a8, *a8, *a8, *a8, *a8, *a8, *a8, *a8]
  a10: &a10 [*a9, *a9, *a9, *a9, *a9, *a9, *a9, *a9, *a9]
  a11: &a11 [*a10, *a10, *a10, *a10, *a10, *a10, *a10, *a10, *a10]
  a12: &a12 [*a11, *a11, *a11, *a11, *a11, *a11, *a11, *a11, *a11]
  a13: &a13 [*a12, *a12, *a12, *a12, *a12, *a12, *a12, *a12, *a12]
  a14: &a14 [*a13, *a13, *a13, *a13, *a13, *a13, *a13, *a13, *a13]
  a15: &a15 [*a14, *a14, *a14, *a14, *a14, *a14, *a14, *a14, *a14]
  a16: &a16 [*a15, *a15, *a15, *a15, *a15, *a15, *a15, *a15, *a15]
  a17: &a17 [*a16, *a16, *a16, *a16, *a16, *a16, *a16, *a16, *a16]
  a18: &a18 [*a17, *a17, *a17, *a17, *a17, *a17, *a17, *a17, *a17]
  a19: &a19 [*a18, *a18, *a18, *a18, *a18, *a18, *a18, *a18, *a18]
  a20: &a20 [*a19, *a19, *a19, *a19, *a19, *a19, *a19, *a19, *a19]
  a21: &a21 [*a20, *a20, *a20, *a20, *a20, *a20, *a20, *a20, *a20]
  a22: &a22 [*a21, *a21, *a21, *a21, *a21, *a21, *a21, *a21, *a21]
  a23: &a23 [*a22, *a22, *a22, *a22, *a22, *a22, *a22, *a22, *a22]
  a24: &a24 [*a23, *a23, *a23, *a23, *a23, *a23, *a23, *a23, *a23]
  a25: &a25 [*a24, *a24, *a24, *a24, *a24, *a24, *a24, *a24, *a24]
  a26: &a26 [*a25, *a25, *a25, *a25, *a25, *a25, *a25, *a25, *a25]
  a27: &a27 [*a26, *a26, *a26, *a26, *a26, *a26, *a26, *a26, *a26]
  a28: &a28 [*a27, *a27, *a27, *a27, *a27, *a27, *a27, *a27, *a27]
  a29: &a29 [*a28, *a28, *a28, *a28, *a28, *a28, *a28, *a28, *a28]


train:
  run_steps: 30
