# Baxter Research Robot, left arm, joint-torque control on top of gravity compensation
# (Liu, Nishioka, Belta, ICRA 2023). Simulated by stlctl/robots/urdf_arm.py (PyBullet, DIRECT mode)
# from stlctl/robots/assets/baxter_left_arm.urdf (numbers: RethinkRobotics/baxter_common 1.2.0, BSD).
# Frame: the arm base frame = world (top of the pedestal; x forward, y to Baxter's left, z up),
# metres. The pedestal stands on the floor 0.93 m below (Rethink's Gazebo spawn height).
name: baxter
description: >-
  Baxter's left arm (7 revolute joints) in PyBullet. Controls are joint torques added to gravity
  compensation; the tool point is the electric gripper's endpoint (frame left_gripper).
system: urdf
# "stlctl:" = a file shipped inside the stlctl package (relative to its directory).
urdf: stlctl:robots/assets/baxter_left_arm.urdf
# Joint order = paper order.
joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2]
control: torque
# Rethink's URDF <dynamics damping> on all 7 joints, set explicitly (see substeps).
joint_damping: 0.7
base: {position: [0, 0, 0], rpy: [0, 0, 0]}

# Control period of the paper, 6 Hz. A horizon of 6 s is 36 steps.
dt: "1/6"
# 200 physics steps per control step = 1.2 kHz. PyBullet applies the joint damping 0.7 explicitly;
# that is stable only for h < 2*I/c = 1.65 ms with the 5.8e-4 kg*m^2 wrist (left_w2): at 240 Hz the
# wrist spins up to PyBullet's velocity cap. 1.2 kHz keeps a safety factor of about 2.
substeps: 200

# Joint order = paper order: left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2.
state: [q1, q2, q3, q4, q5, q6, q7, dq1, dq2, dq3, dq4, dq5, dq6, dq7]

# Torques ADDED to gravity compensation g(q) (inverse dynamics at the current q, dq = ddq = 0,
# recomputed every physics substep; not clipped to the effort limits, see params). The paper's box: 8 N*m on shoulder/elbow, 3 N*m on the wrist
# (16 % / 20 % of the URDF effort limits). Commands outside the box are clipped to it.
controls:
  tau1: {low: -8.0, high: 8.0}
  tau2: {low: -8.0, high: 8.0}
  tau3: {low: -8.0, high: 8.0}
  tau4: {low: -8.0, high: 8.0}
  tau5: {low: -3.0, high: 3.0}
  tau6: {low: -3.0, high: 3.0}
  tau7: {low: -3.0, high: 3.0}

# Uniform initial states: the paper's q0 = [-0.6, -0.75, 0, 0.75, 0, 1.46, 0] +- 0.1 rad, at rest.
# At q0 the tool point is at (0.850, 0.406, 0.203): 0.36 m above the table top, in front of the body
# plane, gripper 6.3 deg off straight down.
init:
  low:  [-0.7, -0.85, -0.1, 0.65, -0.1, 1.36, -0.1, 0, 0, 0, 0, 0, 0, 0]
  high: [-0.5, -0.65,  0.1, 0.85,  0.1, 1.56,  0.1, 0, 0, 0, 0, 0, 0, 0]

signals:
  p:    {map: link_position, link: left_gripper}                # tool point (3), = PyBullet to ~1e-7 m
  tilt: {map: link_tilt, link: left_gripper, axis: [0, 0, 1]}  # gripper axis from straight down (1), rad
  q:    {slice: [0, 7]}               # joint angles (7)
  dq:   {slice: [7, 14]}              # joint velocities (7)

scene:
  boxes:
    # Table top. Upper face at z = -0.155: Rethink's Gazebo demo cafe table (top face 0.775 m
    # above the floor) under a base 0.93 m above the floor. Size from the same cafe-table model;
    # centred at y = 0.30 instead of Gazebo's 0 so that it lies under the left arm's pick and place
    # regions. It starts at x = 0.5435, in front of the pedestal (x <= 0.417).
    - {name: table, center: [1.0, 0.30, -0.175], size: [0.913, 0.913, 0.04]}
    # Its column from the floor to the underside, drawn only.
    - {name: leg, center: [1.0, 0.30, -0.5625], size: [0.08, 0.08, 0.735], collide: false,
       rgba: [0.35, 0.35, 0.35, 1]}
    # The body plane x = 0.50 (a virtual wall; the spec keeps p.x >= x_body), drawn only, as a
    # thin outline (TinyRenderer has no alpha).
    - {name: body_top, center: [0.5, 0.0, 0.45], size: [0.008, 1.2, 0.008], collide: false, rgba: [0.15, 0.35, 0.9, 1]}
    - {name: body_bottom, center: [0.5, 0.0, -0.15], size: [0.008, 1.2, 0.008], collide: false, rgba: [0.15, 0.35, 0.9, 1]}
    - {name: body_left, center: [0.5, 0.6, 0.15], size: [0.008, 0.008, 0.6], collide: false, rgba: [0.15, 0.35, 0.9, 1]}
    - {name: body_right, center: [0.5, -0.6, 0.15], size: [0.008, 0.008, 0.6], collide: false, rgba: [0.15, 0.35, 0.9, 1]}
  balls:
    # Spherical obstacle resting on the table top (bottom at -0.155), between pick and place.
    - {name: obstacle, center: [0.70, 0.325, -0.055], radius: 0.10}
  floor: -0.93
  # The table and the obstacle have collision shapes, but the arm does not collide with them:
  # safety is the spec's job, and contact impulses would make the transitions non-smooth for the
  # learner. The spec constrains the tool point only, so other links (and the finger tips, 3.5 mm
  # beyond it) can pass through table or ball unnoticed. Set true to let PyBullet resolve contacts.
  arm_contacts: false
  camera: {target: [0.45, 0.25, 0.05], distance: 2.2, yaw: 125, pitch: -25}

params:
  gravity: 9.81           # m/s^2; cancelled exactly at every substep unless the effort clip bites
  # What happens when g(q) + u exceeds the URDF effort limit (50 N*m s0..e1, 15 N*m w0..w2):
  # "none" = nothing, the gravity compensation is ideal and only u is bounded (by the box above),
  # as in the paper. Gravity alone needs up to 56 N*m on left_s1 inside the joint limits (46.6 at
  # q0), so "clip_to_effort" (clip(g + u, -effort, effort), saturating motors) would leave only
  # 3.4 of the -8 N*m on s1 at q0 and let the arm sag in extended postures (the scripted
  # reference then fails from 22 of 100 initial states instead of 0). Unclipped, |g + u| <= 64 N*m.
  total_torque: none

# Learning defaults for this robot (stlctl train); everything else is the paper's Baxter column.
train:
  run_steps: 36
  # Uniform random torques in the full box (the paper's first data) end every run in an
  # emergency stop after a median 6 steps (1 s): the gravity-compensated arm is close to a double
  # integrator and white torque noise flings it into the table or the body plane. Measured over
  # 15 runs each: amplitude 1 -> 0% of runs reach 36 steps, 0.3 -> 7%, 0.05 with correlation 0.9
  # -> 47%. The amplitude adapts run by run to let half of the runs finish (see ExploreConfig).
  explore:
    target_survival: 0.5
