# The 4-DOF plain-moments task on the arm plant commanded at the flange, as a driver that
# moves its end effector is: the plant takes PHOMO_FLANGE_TWIST and maps it to the camera
# through its hand-eye transform, here with the camera turned 2.5 rad about the flange's
# z: a closed loop tolerates a mapping off by less than 90 degrees, not by 2.5 rad, so a
# controller that did not map (or mapped wrongly) would not converge (checked by hand: with
# hand_eye rotation 0 in the controller's configuration the run diverges).
camera: {width: 320, height: 240, fovy: 45}
target: {generator: texture, seed: 3, width: 0.5, height: 0.4, pixels: 1024, black_surround: true}
plant: {type: arm, command: flange, hand_eye: [0.01, 0.03, 0.05, 0.0, 0.0, 2.5]}
poses:
  desired: [0.0, 0.0, 1.0, 0.0, 0.0, 0.2]
  start: [0.04, -0.03, 1.15, 0.0, 0.0, 0.55]
