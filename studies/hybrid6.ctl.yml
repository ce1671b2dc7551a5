# phomo-ctl configuration: the six-DOF hybrid. Quartic-weighted six-DOF moments (xn, yn,
# an, rs3 at two shift points, alpha) with L* until their error is small, then the
# luminance over all six DOF, coarse to fine. Better than the default on gravel and on
# coffee, far worse on the generated textures and the astronaut (docs/results.md); its
# detour runs the arm plant into its elbow singularity. Every key not given here is the
# default's (phomo-ctl --print-default-config).
method:
  features: "6dof"
  dof: 6
control:
  lhat: "desired"
hybrid:
  to_luminance: 1.0e-3
  to_moments: 2.0e-2
