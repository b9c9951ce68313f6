# Franka Emika Panda (7 revolute arm joints; the two finger joints are held, not controlled),
# joint-torque control on top of gravity compensation. Simulated by stlctl/robots/urdf_arm.py
# (PyBullet, DIRECT mode) from the URDF shipped with pybullet (pybullet_data/franka_panda/panda.urdf;
# its masses are Franka's, its inertias a uniform 0.1 kg*m^2 placeholder on every link).
# Frame: the arm's base frame = world (x forward, z up), metres. The arm stands on the table top.
name: panda
description: >-
  Franka Panda (7 revolute joints, fingers held) from pybullet_data in PyBullet. Controls are joint
  torques added to gravity compensation; the tool point is the grasp point between the fingers.
system: urdf
urdf: pybullet_data:franka_panda/panda.urdf
joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
control: torque
# The URDF has no joint damping; without any the gravity-compensated arm is a pure double
# integrator whose speed only grows under exploration noise. 1 N*m*s/rad gives the joints time
# constants M/c of 0.6-2.5 s (Baxter's shoulder: 4.5 s), so a held torque tends to a speed.
joint_damping: 1.0
base: {position: [0, 0, 0], rpy: [0, 0, 0]}

# 6 Hz control (a 6 s horizon is 36 steps). The placeholder inertias make every link slow and the
# explicit damping stable for any practical h (2*I/c = 0.2 s), so 50 physics steps (300 Hz) suffice.
dt: "1/6"
substeps: 50

state: [q1, q2, q3, q4, q5, q6, q7, dq1, dq2, dq3, dq4, dq5, dq6, dq7]

# Torques ADDED to gravity compensation g(q) (inverse dynamics, dq = ddq = 0, every substep).
# Sized like Baxter's box relative to the joint-space inertia at q0 (diag M = 1.9, 2.5, 1.9, 1.7,
# 0.8, 0.7, 0.6 kg*m^2): torque/inertia 4-7 rad/s^2 on every joint. A box of 3-5 rad/s^2 (6-8 N*m,
# 3 N*m wrist) was too weak for the scripted reference to follow the pick-and-place path (0.006 m
# of clearance left at the ball). Far inside Franka's limits (87 N*m arm, 12 N*m wrist).
controls:
  tau1: {low: -10.0, high: 10.0}
  tau2: {low: -10.0, high: 10.0}
  tau3: {low: -10.0, high: 10.0}
  tau4: {low: -10.0, high: 10.0}
  tau5: {low: -4.0, high: 4.0}
  tau6: {low: -4.0, high: 4.0}
  tau7: {low: -4.0, high: 4.0}

# Uniform initial states around q0 = [0, -0.31, 0, -2.34, 0, 2.03, 0.785] +- 0.1 rad, at rest: at
# q0 the grasp point is at (0.45, 0.00, 0.35), 0.17 m above the obstacle's top, pointing down.
init:
  low:  [-0.1, -0.41, -0.1, -2.44, -0.1, 1.93, 0.685, 0, 0, 0, 0, 0, 0, 0]
  high: [ 0.1, -0.21,  0.1, -2.24,  0.1, 2.13, 0.885, 0, 0, 0, 0, 0, 0, 0]

signals:
  p:    {map: link_position, link: panda_grasptarget, offset: 0.1}                 # grasp point (3), m
  tilt: {map: link_tilt, link: panda_grasptarget, axis: [0, 0, 1]}    # hand axis from straight down
  q:    {slice: [0, 7]}
  dq:   {slice: [7, 14]}

scene:
  # The table the arm stands on (top face z = 0), and a ball floating 2 cm above it between the
  # pick and place regions of specs/panda_pick_place.stl. Drawn; the arm passes through both
  # (arm_contacts: false): safety is the spec's job, and contacts would make the transitions
  # non-smooth for the learner. The spec constrains the grasp point only.
  boxes:
    - {name: table, center: [0.35, 0.0, -0.02], size: [1.1, 1.2, 0.04]}
    - {name: leg, center: [0.35, 0.0, -0.40], size: [0.08, 0.08, 0.72], collide: false, rgba: [0.35, 0.35, 0.35, 1]}
  balls:
    - {name: obs, center: [0.50, 0.0, 0.10], radius: 0.08}
  floor: -0.76
  arm_contacts: false
  camera: {target: [0.35, 0.0, 0.15], distance: 1.7, yaw: 125, pitch: -25}

params:
  gravity: 9.81
  hold: {panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}   # fingers 4 cm apart, position motors

# Learning defaults for this robot (stlctl train), as for Baxter.
train:
  run_steps: 36
  explore:
    target_survival: 0.5
