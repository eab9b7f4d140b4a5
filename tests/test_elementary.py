"""gyrover.elementary: accuracy against mpmath (a quick version of benchmarks/ulp.py), the
same bits from numpy and numba, C99 special values; and the purity of every kernel
module: no library transcendental, no non-integer power, no reduction whose summation
order depends on the vector width, no fastmath, no fused multiply-add in compiled code."""

from __future__ import annotations

import ast
import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest
from fresh_process import run_fresh
from kernel_scan import kernel_functions, kernel_modules

from gyrover import elementary as el
from gyrover._jit import kernel

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "gyrover"


def _ulp_module():
    spec = importlib.util.spec_from_file_location(
        "gyrover_bench_ulp", ROOT / "benchmarks" / "ulp.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ULP = _ulp_module()

#: Bounds asserted on 10^4 arguments per function; the 10^6 figures are in docs/numerics.md
#: (python benchmarks/ulp.py). fdlibm's own bounds are < 1 ulp for exp, expm1, log, atan;
#: sin/cos and tanh compose two rounded steps, acos and atan2 a quotient or a sqrt first.
BOUND = {
    "sin": 2.0,
    "cos": 2.0,
    "exp": 1.0,
    "expm1": 1.0,
    "log": 1.0,
    "tanh": 2.5,
    "atan": 1.0,
    "atan2": 2.0,
    "acos": 2.0,
    "hypot": 1.5,
}


@pytest.mark.parametrize("i", range(len(ULP.RANGES)), ids=[f"{r[0]} {r[1]}" for r in ULP.RANGES])
def test_error_within_bound_against_mpmath(i):
    name, _, sampler = ULP.RANGES[i]
    m = 10_000 // sum(r[0] == name for r in ULP.RANGES)  # 10^4 arguments per function
    mx, mean = ULP.measure(name, sampler(np.random.default_rng(100 + i), m))
    assert mx <= BOUND[name], (name, mx)
    assert mean < 0.5


@pytest.mark.parametrize("name", list(ULP.FUNCS))
def test_special_values_are_c99s(name):
    worst, bad = ULP.special_cases(name)
    assert not bad
    assert worst <= BOUND[name]


@kernel
def _exp_off_by_4_ulp(x):
    return el.exp_k(x) * (1.0 + 2.0**-50)


def test_the_ulp_measure_can_fail(monkeypatch):
    import mpmath

    x = 0.7
    y = math.exp(x)
    assert ULP.ulp_error(y + 3 * math.ulp(y), mpmath.exp(mpmath.mpf(x))) == pytest.approx(
        3, abs=0.5
    )
    monkeypatch.setitem(ULP.FUNCS, "bad", (_exp_off_by_4_ulp, mpmath.exp, math.exp, 1))
    mx, _ = ULP.measure("bad", (np.random.default_rng(0).uniform(0.1, 0.6, 500),))
    assert mx > 3.0


def test_exact_powers_of_two():
    k = np.arange(-1074.0, 1024.0)
    np.testing.assert_array_equal(el._scale2_k(np.ones_like(k), k), np.ldexp(1.0, k.astype(int)))
    a = np.arange(-1023.0, 1024.0)
    np.testing.assert_array_equal(el._pow2_k(a), np.ldexp(1.0, a.astype(int)))
    # the arrays' path under numba: square-and-multiply, no library call
    np.testing.assert_array_equal(el._pow2_sq_k(a), np.ldexp(1.0, a.astype(int)))
    x = np.ldexp(
        np.random.default_rng(0).uniform(1, 2, 4000), np.arange(-1070, 1023, 0.5).astype(int)[:4000]
    )
    m, e = el._frexp_k(x)
    fm, fe = np.frexp(x)
    np.testing.assert_array_equal(m, 2 * fm)
    np.testing.assert_array_equal(e, fe - 1)
    ms, es = el._frexp_sc_k(x)
    np.testing.assert_array_equal(ms, m)
    np.testing.assert_array_equal(es, e)


def test_signed_zeros_and_identities():
    assert math.copysign(1, el.sin_k(-0.0)) == -1 and el.cos_k(-0.0) == 1.0
    assert el.exp_k(0.0) == 1.0 and el.log_k(1.0) == 0.0 and el.tanh_k(0.0) == 0.0
    assert math.copysign(1, el.tanh_k(-0.0)) == -1
    assert el.atan2_k(0.0, -0.0) == math.pi and el.atan2_k(-0.0, -1.0) == -math.pi
    assert el.hypot_k(3.0, 4.0) == 5.0 and el.acos_k(-1.0) == math.pi and el.acos_k(1.0) == 0.0
    assert math.isnan(el.acos_k(1.0 + 2**-52)) and math.isnan(el.log_k(-1.0))


# --------------------------------------------------------------------------- purity scans
#: numpy names a kernel may use: correctly rounded or exact operations, selections,
#: predicates, constructors and constants. Anything else (np.sin, np.exp, np.sum, np.dot,
#: np.power, np.tanh ...) fails the scan.
NP_ALLOWED = {
    "abs",
    "absolute",
    "sqrt",
    "floor",
    "ceil",
    "rint",
    "trunc",
    "minimum",
    "maximum",
    "copysign",
    "sign",
    "where",
    "logical_not",
    "logical_and",
    "logical_or",
    "isnan",
    "isinf",
    "isfinite",
    "uint64",
    "uint32",
    "int64",
    "float64",
    "bool_",
    "empty",
    "zeros",
    "ones",
    "empty_like",
    "zeros_like",
    "pi",
    "inf",
    "nan",
}
MATH_ALLOWED = {"pi", "inf", "nan", "tau", "e"}


def _kernel_modules() -> list[Path]:
    return kernel_modules()


def _violations(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    out = []
    for fn in kernel_functions(tree):
        for node in ast.walk(fn):
            where = f"{path.relative_to(SRC)}:{getattr(node, 'lineno', '?')} in {fn.name}"
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                mod, attr = node.value.id, node.attr
                if mod in ("np", "numpy") and attr not in NP_ALLOWED:
                    out.append(f"{where}: np.{attr}")
                if mod == "math" and attr not in MATH_ALLOWED:
                    out.append(f"{where}: math.{attr}")
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
                e = node.right
                if not (isinstance(e, ast.Constant) and isinstance(e.value, int)):
                    out.append(f"{where}: ** {ast.unparse(e)}")
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
                out.append(f"{where}: @")
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in ("sum", "pow", "divmod")
            ):
                out.append(f"{where}: {node.func.id}()")
    return out


def test_kernel_modules_found():
    names = {p.name for p in _kernel_modules()}
    assert {
        "model.py",
        "elementary.py",
        "_rng.py",
        "kernels.py",
        "geometry.py",
        "position.py",
        "balance.py",
        "balance_improved.py",
        "line.py",
        "route.py",
    } <= names


def test_no_transcendental_power_or_reduction_in_kernels():
    bad = [v for p in _kernel_modules() for v in _violations(p)]
    assert not bad, "\n".join(bad)


def test_the_scan_catches_each_forbidden_form(tmp_path):
    src = """
@kernel
def k(x, n):
    a = np.exp(x) + np.sum(x) + math.sin(x) + x ** 0.5 + x ** n + (x @ x) + sum(x)
    return a + x ** 2 + np.sqrt(x)
"""
    p = SRC / "_scan_probe.py"
    try:
        p.write_text(src)
        got = _violations(p)
    finally:
        p.unlink()
    kinds = [g.split(": ", 1)[1] for g in got]
    assert kinds.count("np.exp") == 1 and "np.sum" in kinds and "math.sin" in kinds
    assert "** 0.5" in kinds and "** n" in kinds and "@" in kinds and "sum()" in kinds
    assert not any("sqrt" in k or k == "** 2" for k in kinds)


_FASTMATH = re.compile(r"fastmath\s*=|[\"']fastmath[\"']|\bfastmath\(")


def test_no_fastmath_anywhere():
    # in every source file, the generated engine templates of gyrover.batch included
    assert _FASTMATH.search("@njit(cache=True, fastmath=True)")
    hits = [
        f"{p.relative_to(SRC)}:{i + 1}"
        for p in SRC.rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines())
        if _FASTMATH.search(line)
    ]
    assert not hits, hits


def test_every_compiled_entry_point_uses_numpys_error_model():
    # Python's error model tests every division for zero to raise ZeroDivisionError; the
    # branch makes results differ from the numpy engine's inf (and then non_finite) and
    # keeps LLVM from vectorising a lane loop (the lane step had no SIMD code with it)
    import ast

    bad = []
    for p in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(p.read_text())):
            if not (isinstance(node, ast.Call) and (
                    getattr(node.func, "id", None) == "njit"
                    or getattr(node.func, "attr", None) == "njit")):
                continue
            kw = {k.arg: k.value for k in node.keywords}
            em = kw.get("error_model")
            if not (isinstance(em, ast.Constant) and em.value == "numpy"):
                bad.append(f"{p.relative_to(SRC)}:{node.lineno}")
    assert not bad, bad


_FMA = re.compile(r"\bv?f(n)?m(add|sub)(132|213|231)?[sp][sd]\b")


def test_fma_pattern_matches_the_instructions():
    assert _FMA.search("\tvfmadd231sd\t%xmm1, %xmm2, %xmm0")
    assert _FMA.search("vfnmsub213pd %zmm1, %zmm2, %zmm3")
    assert not _FMA.search("\tvmulsd\t%xmm1, %xmm2, %xmm0\n\tvaddpd %ymm0, %ymm1, %ymm2")


def test_no_fused_multiply_add_in_compiled_elementary_functions():
    from numba import njit

    @njit(cache=False)
    def loop(x, y):
        out = np.empty_like(x)
        for i in range(x.size):
            s, c = el.sincos_k(x[i])
            out[i] = (
                s
                + c
                + el.exp_k(x[i])
                + el.expm1_k(y[i])
                + el.log_k(y[i])
                + el.tanh_k(x[i])
                + el.atan2_k(y[i], x[i])
                + el.acos_k(0.5 * s)
                + el.hypot_k(x[i], y[i])
            )
        return out

    x = np.linspace(-3, 3, 64)
    loop(x, x * x + 0.1)
    asm = "\n".join(loop.inspect_asm().values())
    assert "vmulsd" in asm or "mulsd" in asm or "vmulpd" in asm
    assert not _FMA.search(asm)


_ENGINE_ASM = """
import sys, warnings
import numpy as np
from gyrover import Params
from gyrover._rng import seed_for
from gyrover.batch import compile_engine, rollout_numba
from gyrover.control import get_controller
from gyrover.hardware import Realism, build_robot
from gyrover.scenario import load_scenario
from gyrover.sim import make_batch_spec

for task, name in (("balance", "improved"), ("route", "improved")):
    c = get_controller(task, name)
    sc = load_scenario(task, name)
    rb = build_robot(c.plant, Realism.preset("paper"))
    spec = make_batch_spec(c, np.repeat(sc.s0[None], 2, 0), plant_params=Params().as_array(),
                           gains=c.gain_vector(sc.gains), ref=sc.ref, distance=sc.task.distance,
                           robot=rb, hw_params=rb.hp, seeds=seed_for(1, np.arange(2)),
                           duration=0.01, control_period=1e-3)
    rollout_numba(spec)
    fn = compile_engine(spec).fn  # the per-run driver: its library links every kernel in
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Inspection disabled for cached code" must not pass
        for asm in fn.inspect_asm().values():
            sys.stdout.write(asm)
"""


def test_no_fused_multiply_add_in_the_compiled_engines(tmp_path):
    """The engine entry points compiled afresh (numba cannot inspect cached code): the
    balance/improved and route/improved engines with the paper hardware cover every law
    kernel family, the plant, the hardware layer and the noise."""
    asm = run_fresh(_ENGINE_ASM, tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert len(asm) > 100_000 and re.search(r"\bv?mul[sp]d\b", asm)
    assert not _FMA.search(asm), _FMA.search(asm).group(0)
