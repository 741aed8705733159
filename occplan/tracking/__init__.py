"""The tracker (section 4): the occlusion-aware likelihood (eqs. 3-6, one occlusion model per prior
kind), its numba kernels, the random-waypoint proposal, recovery, resampling, and the auxiliary
particle filter (ASIR, Fig. 4) that composes them.

May import: `occplan.priors`, `occplan.model` and the base layer.
"""
