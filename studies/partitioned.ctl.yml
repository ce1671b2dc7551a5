# phomo-ctl configuration: the partitioned six-DOF servo. The quartic-weighted 4-DOF
# moments (xn, yn, an, alpha) with Lhat = (L + L*) / 2 drive vx, vy, vz, wz (the optical
# axis keeps its direction: the tilt is taken up by translation), then the luminance,
# first on images averaged down to 40 pixels wide, then at full resolution, drives all
# six DOF. On the arm plant its path stays near the straight line (the six-DOF moments'
# detour runs the arm into its elbow singularity); on dense textures it converges from
# fewer starts than the default on some pictures and more on others (docs/results.md).
# Every key not given here is the default's (phomo-ctl --print-default-config).
method:
  features: "4dof"
  dof: 6
control:
  lhat: "mean"
hybrid:
  to_luminance: 1.0e-3
  to_moments: 0.2
