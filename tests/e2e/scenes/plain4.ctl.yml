method:
  kind: "moments"
  weight: "none"
  features: "4dof"
control:
  gain: 1.0
  lhat: "desired"
  zstar: 1.0
converged:
  error: 2.0e-4       # the 8-bit quantization floor of these features is ~1e-4
  frames: 5
