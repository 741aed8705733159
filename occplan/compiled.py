"""numba, set up once for every compiled kernel of the package: import `njit` (and `numba`) from here.

On a CPU with AVX-512, LLVM's tuning for it prefers 256-bit vectors (`prefer-256-bit`), so the
kernels' SIMD loops over particles ran four doubles wide on a machine that can run eight. Here the
host's features are passed to numba with that preference turned off, before anything is compiled:
the same IEEE operations per lane, only wider, so every result is bit for bit the 256-bit build's
(tests/test_golden.py, tests/test_kernels_block.py and the bench's `same` column under both), and
the tracker's step is about 15-20% faster (docs/performance.md, "Wider vectors"). numba's cache
is keyed by the features, so the two builds never mix. A user's own `NUMBA_CPU_NAME` or
`NUMBA_CPU_FEATURES` is left alone, and `OCCPLAN_VECTOR_WIDTH=256` keeps LLVM's preference. numba
fixes the features when its first function is decorated, so a program that decorates its own
numba functions before importing occplan keeps the default build (the same results, narrower).
"""

from __future__ import annotations

import os

import numba
import numba.core.registry
from numba import njit

__all__ = ["njit", "numba", "vector_features"]


def vector_features(host: str) -> str | None:
    """The feature string numba should compile for, given the host's (LLVM's `+avx512f,...`):
    the host's with 256-bit vectors no longer preferred when it has AVX-512F; None to leave
    numba's default."""
    if "+avx512f" not in host.split(","):
        return None
    return host + ",-prefer-256-bit"


def _set_up() -> None:
    if numba.config.CPU_NAME is not None or numba.config.CPU_FEATURES is not None:
        return  # the user's NUMBA_CPU_NAME / NUMBA_CPU_FEATURES
    if os.environ.get("OCCPLAN_VECTOR_WIDTH", "").strip() == "256":
        return
    if "_toplevel_target_context" in numba.core.registry.cpu_target.__dict__:
        return  # numba code compiled before this import fixed the features: keep them
    from llvmlite import binding

    features = vector_features(binding.get_host_cpu_features().flatten())
    if features is not None:
        numba.config.CPU_FEATURES = features


_set_up()
