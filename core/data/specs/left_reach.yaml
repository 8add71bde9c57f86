# Something the seed did not run: reach with the LEFT hand to the right-hand reference target
# mirrored about the feet's mid-plane, while the right hand holds where it starts (a controller
# task, not scored), with both the CoM goal and a middle CoM waypoint free: theta is 6-D.
# The original waypoints mirror the reaching scenario's (middle: halfway from the start).
version: 1
name: left-hand reach, right hand holds, two CoM waypoints free
robot:
  model: iCubGazeboV2_5
  posture: {l_shoulder_pitch: -0.52, l_shoulder_roll: 0.52, l_shoulder_yaw: 0.0, l_elbow: 0.785,
    l_wrist_prosup: 0.0, l_wrist_pitch: 0.0, l_wrist_yaw: 0.698, r_shoulder_pitch: -0.52,
    r_shoulder_roll: 0.52, r_shoulder_yaw: 0.0, r_elbow: 0.785, r_wrist_prosup: 0.0,
    r_wrist_pitch: 0.0, r_wrist_yaw: 0.698}
  setup: standing
tasks:
- name: com
  kind: com
  kp: 50.0
  kd: null
  weight: 1.0
  trajectory:
    waypoints: [com_middle, com_goal]
    v_max: 0.1
    a_max: 0.1
- name: r_hand
  frame: r_hand
  kind: frame_position
  offset: [0.05, 0.0, 0.0]
  kp: 40.0
  kd: null
  weight: 0.001
- name: l_hand
  frame: l_hand
  kind: frame_position
  offset: [0.05, 0.0, 0.0]
  kp: 40.0
  kd: null
  weight: 0.001
  trajectory:
    waypoints: [target]
    v_max: 0.1
    a_max: 0.1
- {name: posture, kind: posture, kp: 1.0, kd: 2.0, weight: 0.0001}
- name: torso
  kind: frame_position
  frame: chest
  axes: [0, 1]
  kp: 1.0
  kd: 2.0
  weight: 0.05
parameters:
  com_middle:
    original: [0.013, -0.05, 0.531]
    lower: [-0.02, -0.16, 0.38]
    upper: [0.06, 0.02, 0.56]
  com_goal:
    original: [0.015, -0.03, 0.51]
    lower: [-0.02, -0.16, 0.38]
    upper: [0.06, 0.02, 0.52]
  target:
    value: [0.36, 0.09, 0.5]
cost:
  tasks: [com, l_hand]
  convention: original
  weights: {tracking: 1.0, goal: 1.0, energy: 1.0}
finish: {task: l_hand, point: target, radius: 0.03}
time_limit_factor: 2.5
fall:
  com_error: 0.1
  watch_from: 0.0
  allowed_bodies: [l_ankle_2, r_ankle_2]
control: {rate: 100, controller: weighted_qp}
