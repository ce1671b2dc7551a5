# The light changes of light-gravel.yml seen by a camera with temporal noise, as every real sensor has:
# Gaussian read noise of sigma 1 gray level on each servoed frame (the taught image from the
# clean scene, as there). Without it, a gain or a gradient on the simulator's noiseless 8-bit
# render is rounded again to 8 bits, and the rounding pattern is the same on every frame at a
# pose: on a low-contrast view (rocket) it biases the alignment's weakly determined direction
# (a sideways shift with the tilt that hides it) by 0.1-0.6 mm (docs/results.md, the probe with a
# float frame). A camera's own noise makes that pattern differ frame to frame.
scene: gravel.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}
control: {iterations: 300, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-4, pose_deg: 0.01}  # the goal of issue 20: 0.1 mm, 0.01 deg
conditions:
  - {name: clean, faults: {noise_sigma: 1}}
  - {name: gain0.6, faults: {gain: 0.6, noise_sigma: 1}}
  - {name: gain0.8, faults: {gain: 0.8, noise_sigma: 1}}
  - {name: gain1.25, faults: {gain: 1.25, noise_sigma: 1}}
  - {name: gain1.5, faults: {gain: 1.5, noise_sigma: 1}}
  - {name: bias-30, faults: {bias: -30, noise_sigma: 1}}
  - {name: bias+30, faults: {bias: 30, noise_sigma: 1}}
  - {name: gradient+20, faults: {gradient: 0.2, noise_sigma: 1}}
  - {name: gradient-20, faults: {gradient: -0.2, noise_sigma: 1}}
methods:
  - {name: default, config: default}
# kind patch: the moment law on the taught patch's moments (docs/method.md); not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
