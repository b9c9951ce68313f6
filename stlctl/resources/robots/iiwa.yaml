# KUKA LBR iiwa 14 R820 (7 revolute joints), joint-torque control on top of gravity compensation.
# Simulated by stlctl/robots/urdf_arm.py (PyBullet, DIRECT mode) from the URDF shipped with
# pybullet (pybullet_data/kuka_iiwa/model.urdf; its masses and inertias are Bullet's estimates).
# Frame: the arm's base frame = world (x forward, z up), metres. The arm stands on the table top.
name: iiwa
description: >-
  KUKA iiwa (7 revolute joints) from pybullet_data in PyBullet. Controls are joint torques added
  to gravity compensation; the tool point is the flange centre (4.5 cm beyond lbr_iiwa_link_7).
system: urdf
urdf: pybullet_data:kuka_iiwa/model.urdf
joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4, lbr_iiwa_joint_5,
         lbr_iiwa_joint_6, lbr_iiwa_joint_7]
control: torque
# The URDF's own value on every joint. Explicit damping is stable only for h < 2*I/c: the
# 0.001 kg*m^2 flange (link 7) allows h < 4 ms.
joint_damping: 0.5
base: {position: [0, 0, 0], rpy: [0, 0, 0]}

# 6 Hz control as for Baxter (a 6 s horizon is 36 steps). 100 physics steps per control step =
# 600 Hz (h = 1.67 ms, a safety factor of 2.4 on the wrist's damping limit) at 5 ms per step.
dt: "1/6"
substeps: 100

state: [q1, q2, q3, q4, q5, q6, q7, dq1, dq2, dq3, dq4, dq5, dq6, dq7]

# Torques ADDED to gravity compensation g(q) (inverse dynamics, dq = ddq = 0, every substep).
# Sized like Baxter's box relative to the joint-space inertia at q0 (diag M = 1.15, 1.86, 0.52,
# 0.54, 0.013, 0.009, 0.001 kg*m^2): full torque for 1 s moves the tool by about as much as
# Baxter's box does (0.3-0.8 m), so random exploration neither stands still nor flings the arm.
# The wrist's inertia is tiny, so its box is set by the damping instead: 1 N*m / 0.5 = 2 rad/s
# steady rate (Baxter: 3 / 0.7 = 4.3 rad/s). The URDF's 300 N*m effort limits are never near.
controls:
  tau1: {low: -4.0, high: 4.0}
  tau2: {low: -6.0, high: 6.0}
  tau3: {low: -4.0, high: 4.0}
  tau4: {low: -4.0, high: 4.0}
  tau5: {low: -1.0, high: 1.0}
  tau6: {low: -1.0, high: 1.0}
  tau7: {low: -1.0, high: 1.0}

# Uniform initial states around q0 = [0, 0.48, 0, -1.79, 0, 0.88, 0] +- 0.1 rad, at rest: at q0
# the tool point is at (0.50, 0.00, 0.35), 0.17 m above the obstacle's top, pointing straight down.
init:
  low:  [-0.1, 0.38, -0.1, -1.89, -0.1, 0.78, -0.1, 0, 0, 0, 0, 0, 0, 0]
  high: [ 0.1, 0.58,  0.1, -1.69,  0.1, 0.98,  0.1, 0, 0, 0, 0, 0, 0, 0]

signals:
  p:    {map: link_position, link: lbr_iiwa_link_7, offset: [0, 0, 0.045]}   # flange centre (3), m
  tilt: {map: link_tilt, link: lbr_iiwa_link_7, axis: [0, 0, 1]}             # tool axis from straight down
  q:    {slice: [0, 7]}
  dq:   {slice: [7, 14]}

scene:
  # The table the arm stands on (top face z = 0), and a ball floating 2 cm above it between the
  # pick and place regions of specs/iiwa_pick_place.stl. Drawn; the arm passes through both
  # (arm_contacts: false): safety is the spec's job, and contacts would make the transitions
  # non-smooth for the learner. The spec constrains the tool point only.
  boxes:
    - {name: table, center: [0.40, 0.0, -0.02], size: [1.2, 1.2, 0.04]}
    - {name: leg, center: [0.40, 0.0, -0.40], size: [0.08, 0.08, 0.72], collide: false, rgba: [0.35, 0.35, 0.35, 1]}
  balls:
    - {name: obs, center: [0.55, 0.0, 0.10], radius: 0.08}
  floor: -0.76
  arm_contacts: false
  camera: {target: [0.40, 0.0, 0.15], distance: 1.9, yaw: 125, pitch: -25}

params:
  gravity: 9.81

# Learning defaults for this robot (stlctl train), as for Baxter.
train:
  run_steps: 36
  explore:
    target_survival: 0.5
