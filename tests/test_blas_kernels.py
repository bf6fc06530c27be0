"""The same-bits promises hold under every BLAS kernel: the tests marked ``determinism`` (the
promises whose arithmetic goes through a matrix product: the network's forward pass and
training) rerun with OpenBLAS made to use each CPU kernel this project's machines have shown.

OpenBLAS built with DYNAMIC_ARCH picks its kernel at load time from the CPU, or from
``OPENBLAS_CORETYPE``; machines here set that variable, so a promise that held only under
the kernel of the developer's machine would fail on another. Each kernel runs in a fresh
interpreter (the choice is made once, when the library loads), and only where this CPU has the
instructions the kernel needs.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from support import ROOT

#: kernel -> the /proc/cpuinfo flags its instructions need
KERNELS = {"Haswell": {"avx2", "fma"}, "SkylakeX": {"avx512f", "avx512bw", "avx512vl"},
           "Zen": {"avx2", "fma"}, "Sandybridge": {"avx"}, "Prescott": {"pni"}}

_CORENAME = """
import ctypes, glob, os, numpy
libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), os.pardir, "numpy.libs",
                              "*openblas*.so*"))
lib = ctypes.CDLL(libs[0])
fn = next(getattr(lib, n) for n in ("scipy_openblas_get_corename64_",
          "scipy_openblas_get_corename", "openblas_get_corename") if hasattr(lib, n))
fn.restype = ctypes.c_char_p
print(fn().decode())
"""


def _dynamic_openblas() -> bool:
    config = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
    return "openblas" in config.get("name", "") and \
        "DYNAMIC_ARCH" in config.get("openblas configuration", "")


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            return {w for line in f if line.startswith("flags") for w in line.split()[2:]}
    except OSError:
        return set()


def _env(kernel: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_L2_SIZE"}
    env.update(OPENBLAS_CORETYPE=kernel, PYTHONHASHSEED="0")
    return env


@pytest.mark.slow
@pytest.mark.parametrize("kernel", list(KERNELS))
def test_determinism_tests_pass_under_each_openblas_kernel(kernel):
    if not _dynamic_openblas():
        pytest.skip("NumPy's BLAS is not an OpenBLAS built with DYNAMIC_ARCH: no kernels")
    missing = KERNELS[kernel] - _cpu_flags()
    if missing:
        pytest.skip(f"this CPU lacks {', '.join(sorted(missing))} for the {kernel} kernel")
    # OpenBLAS names the kernel it loaded (Zen loads Haswell's, Prescott an older one's)
    chosen = subprocess.run([sys.executable, "-c", _CORENAME], env=_env(kernel),
                            capture_output=True, text=True, timeout=120).stdout.strip()
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", "determinism", "-p",
                          "no:cacheprovider", "tests"], cwd=ROOT, env=_env(kernel),
                         capture_output=True, text=True, timeout=1200)
    assert run.returncode == 0, \
        f"under {kernel} ({chosen}):\n{run.stdout[-4000:]}\n{run.stderr[-2000:]}"
    assert " passed" in run.stdout and " failed" not in run.stdout
