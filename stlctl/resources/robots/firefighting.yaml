# Fire fighting with three iRobot Create 2 (Liu, Nishioka, Belta, ICRA 2023, Sec. VI, phi_2).
# Simulated by stlctl/robots/fleet.py (PyBullet, DIRECT mode) from stlctl/robots/assets/create2.urdf
# (numbers: AutonomyLab/create_robot create_description 3.1.0, BSD). Robots 1 and 2 are the
# ambulances, robot 3 the fire engine. Frame: the arena floor, x east, y north, metres.
name: firefighting
description: >-
  Two ambulances start in the hospital, drive to the fire within 8 s and are back in the hospital
  in [8 s, 15 s]; the fire engine starts in the fire station, reaches the hydrant, and is at the
  fire during [10 s, 15 s]. The robots keep apart and stay inside the arena.
system: fleet

# The paper's 3 Hz control rate: 15 s is 45 steps.
dt: "1/3"
# 40 physics steps per control step = 120 Hz. Measured on this model: straight-line speed and
# yaw rate track their commands to < 0.1 % at 120 Hz as at 240 Hz, for half the cost; at 60 Hz
# two bodies closing at 1.5 m/s move 2.5 cm per physics step into each other before contact.
substeps: 40

state: [px1, py1, s1, c1, px2, py2, s2, c2, px3, py3, s3, c3]

# The paper's box. v = 0.75 exceeds the real Create 2's 0.5 m/s wheel cap (its Open Interface's +-500 mm/s);
# the simulated motors follow it.
controls:
  v1:     {low: 0.0, high: 0.75}
  omega1: {low: -1.5707963267948966, high: 1.5707963267948966}
  v2:     {low: 0.0, high: 0.75}
  omega2: {low: -1.5707963267948966, high: 1.5707963267948966}
  v3:     {low: 0.0, high: 0.75}
  omega3: {low: -1.5707963267948966, high: 1.5707963267948966}

# Ambulances uniform in the hospital facing east +-45 deg, the engine uniform in the fire station
# facing west +-45 deg (the ranges of the authors' simulation). Rejection-sampled 0.55 m apart:
# the spec's distance d = 0.45 plus 0.1 m, so the safety terms hold at t = 0 with a margin.
init:
  robots:
    - {region: hospital, heading_deg: [-45, 45]}
    - {region: hospital, heading_deg: [-45, 45]}
    - {region: fire_station, heading_deg: [135, 225]}
  min_separation: 0.55

signals:
  p1: {state: [px1, py1]}
  p2: {state: [px2, py2]}
  p3: {state: [px3, py3]}
  h1: {map: fleet_heading, robot: 1}    # heading angles, rad (atan2 of the sin/cos pair)
  h2: {map: fleet_heading, robot: 2}
  h3: {map: fleet_heading, robot: 3}

structure: {sincos: [[2, 3], [6, 7], [10, 11]]}

# Layout of the authors' simulation (RL-STL, training.py): arena x in [0, 10], y in [1, 9];
# hospital [0.5, 2] x [3, 7]; fire a disc at (5, 5) of radius 0.94; hydrant a disc at (7, 7) of
# radius 0.36; engine start [8, 9.5] x [4, 6]. Fire and hydrant are squares here, between the
# inscribed and circumscribed squares of those discs. Shortest paths at 0.75 m/s: hospital ->
# fire 2.2-3.9 m (2.9-5.2 s of the 8 s), station -> hydrant -> fire 2.3-4.8 m (3.1-6.4 s of 10 s).
# The scripted reference (stlctl/robots/fleet_reference.py) turns and yields, and gets the
# ambulances to the fire at 3.3-5.7 s, back in the hospital at 9.3-11.3 s, the engine to the
# fire at 6.3-9.0 s.
# Must match the regions in specs/firefighting.stl (tests/test_fleet.py checks).
scene:
  arena: {lo: [0.0, 1.0], hi: [10.0, 9.0]}
  regions:
    hospital:     {lo: [0.5, 3.0], hi: [2.0, 7.0]}
    fire:         {lo: [4.2, 4.2], hi: [5.8, 5.8]}
    hydrant:      {lo: [6.7, 6.7], hi: [7.3, 7.3]}
    fire_station: {lo: [8.0, 4.0], hi: [9.5, 6.0]}

params:
  n_robots: 3
  wheel_torque: 0.3      # N*m per wheel motor: 0 -> 0.5 m/s in ~0.2 s, below the body's tip-back limit
  wheel_friction: 1.0    # rubber on a hard floor (PyBullet multiplies the two bodies' coefficients)
  caster_friction: 0.0   # a free ball caster
  body_friction: 0.5     # body-to-body contact

train:
  run_steps: 45
  # The paper's fire-fighting settings (N_0 = 50 initial runs, N_s = 20 per cycle, M = 200 rollouts, N_z = 20).
  cycles: 4
  n_init_runs: 50
  runs_per_cycle: 20
  # The authors' fire-fighting code uses a 2 x 64 LSTM (the paper says 3 x 64): 15-20% less time
  # per improvement step; with 3 x 64 a whole run took 10.1 min on this machine (target 10).
  policy:
    layers: 2
  cbf:
    alpha: 0.5
    weights: [1.0, 0.03, 1.0, 0.03, 1.0, 0.03]   # 0.03 on each angular speed, as the paper
