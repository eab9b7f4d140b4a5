"""The vector-width setting of the compiled engines (gyrover._isa)."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import pytest

from gyrover import _isa as isa


def test_setting_is_validated(monkeypatch):
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "1024")
    with pytest.raises(ValueError, match="256 or 512"):
        isa.vector_width_setting()
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "256")
    assert isa.vector_width_setting() == "256"
    monkeypatch.delenv("GYROVER_VECTOR_WIDTH")
    assert isa.vector_width_setting() == "512"


def test_configure_leaves_numba_alone_when_asked(monkeypatch):
    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "256")
    assert isa.configure() is None and numba.config.CPU_FEATURES is None
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "512")
    monkeypatch.setenv("NUMBA_CPU_FEATURES", "+avx2")  # the user's own choice wins
    assert isa.configure() is None and numba.config.CPU_FEATURES is None


def test_configure_on_this_cpu(monkeypatch):
    import llvmlite.binding as llvm

    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    monkeypatch.delenv("NUMBA_CPU_FEATURES", raising=False)
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "512")
    host = llvm.get_host_cpu_features().flatten()
    got = isa.configure()
    if "+avx512f" in host.split(","):
        assert got == host + ",-prefer-256-bit" == numba.config.CPU_FEATURES
    else:
        assert got is None


# In a fresh process: import every gyrover module, then see which features numba's code
# generator was built with. A module that declares a cached dispatcher at import time
# (full.model's rhs_compiled) builds it; before the setting moved into gyrover._jit, that
# happened first and the engines ran on 256-bit vectors whatever the setting said.
_PROBE = """
import importlib, pkgutil, gyrover
for m in sorted(pkgutil.walk_packages(gyrover.__path__, "gyrover."), key=lambda m: m.name):
    if m.name != "gyrover.__main__":
        importlib.import_module(m.name)
import llvmlite.binding as llvm
from numba.core.registry import cpu_target
print(llvm.get_host_cpu_features().flatten())
print(cpu_target.target_context.codegen()._tm_features)
"""


@pytest.mark.parametrize("width", ["512", "256"])
def test_the_setting_reaches_the_code_generator_whatever_is_imported(width):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CPU_FEATURES"}
    env["GYROVER_VECTOR_WIDTH"] = width
    r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                       check=True)
    host, used = r.stdout.strip().splitlines()[-2:]
    if width == "512" and "+avx512f" in host.split(","):
        assert used == host + ",-prefer-256-bit"
    else:
        assert used == host
