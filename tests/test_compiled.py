"""occplan.compiled: numba compiles the kernels for the host's full vector width (AVX-512 without
LLVM's 256-bit preference), and only that changes: tests/test_golden.py's stored runs, made with
256-bit vectors, are reproduced to the last digit by the wider build."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import pytest
from llvmlite import binding

import occplan.compiled  # noqa: F401 (the set-up under test)
from occplan.compiled import vector_features

HOST = binding.get_host_cpu_features().flatten()


def test_only_an_avx512_host_gets_the_wide_vectors():
    assert vector_features("+sse2,+avx2,-avx512f,+fma") is None
    assert (
        vector_features("+sse2,+avx2,+avx512f,+fma") == "+sse2,+avx2,+avx512f,+fma,-prefer-256-bit"
    )


@pytest.mark.skipif("+avx512f" not in HOST.split(","), reason="the host has no AVX-512")
def test_the_package_compiles_with_the_hosts_full_vector_width():
    if os.environ.get("NUMBA_CPU_FEATURES") or os.environ.get("NUMBA_CPU_NAME"):
        pytest.skip("the user's own numba CPU settings")
    assert numba.config.CPU_FEATURES == HOST + ",-prefer-256-bit"


WIDE = """
import re
import numpy as np
from occplan.compiled import njit

@njit(fastmath=True, cache=False)
def axpy(x, y, out):
    for i in range(x.shape[0]):
        out[i] = x[i] * y[i] + 2.0

a = np.ones(1000)
axpy(a, a.copy(), np.empty(1000))
asm = list(axpy.inspect_asm().values())[0]
print(len(re.findall("zmm", asm)))
"""


def _zmm(env: dict) -> int:
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CPU", "OCCPLAN_V"))}
    run = subprocess.run(
        [sys.executable, "-c", WIDE], env={**clean, **env}, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    return int(run.stdout.strip())


@pytest.mark.skipif("+avx512f" not in HOST.split(","), reason="the host has no AVX-512")
def test_a_kernel_compiled_through_occplan_uses_512_bit_vectors_unless_opted_out():
    assert _zmm({}) > 0
    assert _zmm({"OCCPLAN_VECTOR_WIDTH": "256"}) == 0


def test_numba_code_compiled_before_occplan_keeps_the_features_it_fixed():
    code = (
        "import numba\n@numba.njit\ndef f(x):\n    return x\nf(1)\n"
        "import occplan.compiled\nprint(numba.config.CPU_FEATURES)"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CPU", "OCCPLAN_V"))}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "None"


def test_a_users_numba_settings_and_the_256_bit_opt_out_are_kept():
    code = "import occplan.compiled, numba; print(numba.config.CPU_FEATURES)"
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CPU")}
    out = subprocess.run(
        [sys.executable, "-c", code], env={**env, "OCCPLAN_VECTOR_WIDTH": "256"},
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    assert out == "None"
    own = "+sse2,+avx2"
    out = subprocess.run(
        [sys.executable, "-c", code], env={**env, "NUMBA_CPU_FEATURES": own},
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    assert out == own


def test_every_kernel_module_takes_numba_from_occplan_compiled():
    """A module that decorated its kernels with numba's own `njit` before `occplan.compiled` ran
    would fix numba's features at the narrower default for the whole process."""
    import re
    from pathlib import Path

    root = Path(occplan.compiled.__file__).parent
    direct = re.compile(r"^\s*(from numba import |import numba\s*$)", re.M)
    offenders = [
        str(p.relative_to(root.parent))
        for p in sorted(root.rglob("*.py"))
        if p.name != "compiled.py" and direct.search(p.read_text())
    ]
    assert offenders == []
