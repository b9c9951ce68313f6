# Fire fighting with 6 iRobot Create 2: 2 teams of the paper's phi_2 scene (robots/firefighting.yaml),
# team j (a, b, ...) shifted 4 m north per team in one arena. Robots 3j+1 and 3j+2 are team j's
# ambulances, robot 3j+3 its fire engine. Every pair of robots keeps apart (specs/firefighting6.stl:
# 15 distance rows); neighbouring hospitals touch, so robots of two teams may start 0.55 m apart.
name: firefighting6
description: >-
  2 fire-fighting teams (two ambulances and a fire engine each) in one arena: each team's
  ambulances start in its hospital, drive to its fire within 8 s and are back in the hospital in
  [8 s, 15 s]; its engine starts in its fire station, reaches its hydrant and is at its fire during
  [10 s, 15 s]. All 6 robots keep apart and stay inside the arena.
system: fleet
dt: "1/3"
substeps: 40   # 120 Hz physics, as robots/firefighting.yaml

state: [px1, py1, s1, c1, px2, py2, s2, c2, px3, py3, s3, c3, px4, py4, s4, c4, px5, py5, s5, c5, px6, py6, s6, c6]

controls:   # the paper's box per robot (robots/firefighting.yaml)
  v1:      {low: 0.0, high: 0.75}
  omega1:  {low: -1.5707963267948966, high: 1.5707963267948966}
  v2:      {low: 0.0, high: 0.75}
  omega2:  {low: -1.5707963267948966, high: 1.5707963267948966}
  v3:      {low: 0.0, high: 0.75}
  omega3:  {low: -1.5707963267948966, high: 1.5707963267948966}
  v4:      {low: 0.0, high: 0.75}
  omega4:  {low: -1.5707963267948966, high: 1.5707963267948966}
  v5:      {low: 0.0, high: 0.75}
  omega5:  {low: -1.5707963267948966, high: 1.5707963267948966}
  v6:      {low: 0.0, high: 0.75}
  omega6:  {low: -1.5707963267948966, high: 1.5707963267948966}

# As robots/firefighting.yaml per team: ambulances in their hospital facing east +-45 deg, the
# engine in its fire station facing west +-45 deg, all robots 0.55 m apart (d = 0.45 + 0.1).
init:
  robots:
    - {region: hospital_a, heading_deg: [-45, 45]}
    - {region: hospital_a, heading_deg: [-45, 45]}
    - {region: station_a, heading_deg: [135, 225]}
    - {region: hospital_b, heading_deg: [-45, 45]}
    - {region: hospital_b, heading_deg: [-45, 45]}
    - {region: station_b, heading_deg: [135, 225]}
  min_separation: 0.55

signals:
  p1: {state: [px1, py1]}
  p2: {state: [px2, py2]}
  p3: {state: [px3, py3]}
  p4: {state: [px4, py4]}
  p5: {state: [px5, py5]}
  p6: {state: [px6, py6]}
  h1: {map: fleet_heading, robot: 1}
  h2: {map: fleet_heading, robot: 2}
  h3: {map: fleet_heading, robot: 3}
  h4: {map: fleet_heading, robot: 4}
  h5: {map: fleet_heading, robot: 5}
  h6: {map: fleet_heading, robot: 6}

structure: {sincos: [[2, 3], [6, 7], [10, 11], [14, 15], [18, 19], [22, 23]]}

# Team j's regions are robots/firefighting.yaml's shifted by 4 j m in y; the arena grows to match.
# Must match the regions in specs/firefighting6.stl (tests/test_fleet_scale.py checks).
scene:
  arena: {lo: [0.0, 1.0], hi: [10.0, 13.0]}
  regions:
    hospital_a: {lo: [0.5, 3.0], hi: [2.0, 7.0]}
    fire_a:     {lo: [4.2, 4.2], hi: [5.8, 5.8]}
    hydrant_a:  {lo: [6.7, 6.7], hi: [7.3, 7.3]}
    station_a:  {lo: [8.0, 4.0], hi: [9.5, 6.0]}
    hospital_b: {lo: [0.5, 7.0], hi: [2.0, 11.0]}
    fire_b:     {lo: [4.2, 8.2], hi: [5.8, 9.8]}
    hydrant_b:  {lo: [6.7, 10.7], hi: [7.3, 11.3]}
    station_b:  {lo: [8.0, 8.0], hi: [9.5, 10.0]}

params:
  n_robots: 6
  wheel_torque: 0.3
  wheel_friction: 1.0
  caster_friction: 0.0
  body_friction: 0.5

train:   # robots/firefighting.yaml's settings
  run_steps: 45
  cycles: 4
  n_init_runs: 50
  runs_per_cycle: 20
  policy:
    layers: 2
  cbf:
    alpha: 0.5
    weights: [1.0, 0.03, 1.0, 0.03, 1.0, 0.03, 1.0, 0.03, 1.0, 0.03, 1.0, 0.03]   # 0.03 on each angular speed
