"""occplan: plan camera deployments with an occlusion-aware ASIR tracker (Ercan et al., IPSN 2007)."""

__version__ = "0.1.0"
