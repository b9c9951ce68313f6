# One iRobot Create 2 (differential drive, stlctl/robots/fleet.py with n_robots 1): a small, fast
# reach-avoid problem for tests and examples (specs/reach_avoid.stl). Frame: x east, y north, metres.
name: unicycle
description: >-
  A single Create 2 starts on the west side, drives around a disc obstacle and parks in a goal
  disc on the east side.
system: fleet
dt: "1/3"
substeps: 40       # 120 Hz physics, as robots/firefighting.yaml
state: [px, py, s, c, px2, py2, s2, c2]
controls:
  v:     {low: 0.0, high: 0.75}
  v2: {low: 0.0, high: 0.75}
  omega2: {low: -1.5, high: 1.5}
  omega: {low: -1.5707963267948966, high: 1.5707963267948966}

# Start anywhere in the start box facing east +-45 deg. The obstacle's keep-out disc begins 1.0 m
# east of the box and the arena's edges are >= 0.4 m away, so every start can go round either side.
init:
  robots:
    - {region: start, heading_deg: [-45, 45]}
    - {region: start, heading_deg: [-45, 45]}
  min_separation: 1000.0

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
  n_robots: 2

train:
  run_steps: 30
