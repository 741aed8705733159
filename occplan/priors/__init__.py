"""Occluder priors (4.4, section 5): a Gaussian (mu_m, Sigma_m) per moving occluder and step, made by
the mode of a `PriorSpec` (`occplan.prior_spec`): none, perfect, the Kalman filter on sensors'
virtual measurements, or the visual hull from the cameras' scan lines.

May import: `occplan.model` and the base layer.
"""
