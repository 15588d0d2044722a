"""Generate the input-output linearization code from the physics (sympy; build/test time only).

The design model's derivative chains are derived *mechanically*: the very code objects of
:func:`~fahvctl.model.physics.derivatives` are re-bound to sympy
(:func:`~fahvctl.model.physics.symbolic`),
the parameter vector becomes the symbols ``p[i]`` (so the generated code takes ``p`` at run
time and works for any parameter file), the two design-model flags are substituted as 0, and
the outputs V and h are differentiated along the vector field by symbolic Lie derivatives:

- ``V' = L_f V``, ``V'' = L_f^2 V``, ``V''' = L_f0^3 V + (L_g1 L_f0^2 V) Phi_c
  + (L_g2 L_f0^2 V) delta_e``;
- ``h' .. h''' = L_f h .. L_f^3 h``, ``h'''' = L_f0^4 h + (L_g L_f0^3 h) u``,

where ``f0 = f(x, 0)`` is the drift and ``g1, g2`` are the input vector fields (the design model
is affine in the inputs; :func:`derive` checks it). The derivation also checks the relative
degrees: V' and V'' and h' to h''' must not depend on the inputs.

The expressions go through common-subexpression elimination and a small printer into
``fahvctl/_iolin_generated.py``, which is committed; the runtime never imports sympy.
Regenerate with::

    python -m fahvctl.model.codegen            # rewrite fahvctl/_iolin_generated.py
    python -m fahvctl.model.codegen --check    # exit 1 if the committed file is stale

``tests/test_iolin.py`` checks that regenerating gives exactly the committed file.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from fahvctl.model import layout

__all__ = ["GENERATED_PATH", "DESIGN_STATES", "derive", "generate_source", "main"]

GENERATED_PATH = Path(__file__).with_name("_iolin_generated.py")
"""Where the generated module lives."""

DESIGN_STATES = (0, 1, 2, 3, 4, 11, 12)
"""Indices in the 13-state plant vector of the design state (V, gamma, h, alpha, Q, Phi,
Phi_dot); the design model depends on nothing else."""

_OUTPUT_NAMES = (
    "V_dot",
    "V_ddot",
    "h_dot",
    "h_ddot",
    "h_dddot",
    "f_V",
    "f_h",
    "b11",
    "b12",
    "b21",
    "b22",
)


def derive():
    """Derive the design model's derivative chains symbolically.

    Returns
    -------
    dict
        ``{"x": state symbols (13,), "p": parameter symbols, "exprs": {name: expr}}`` with the
        names ``V_dot, V_ddot, h_dot, h_ddot, h_dddot, f_V, f_h, b11, b12, b21, b22``.

    Raises
    ------
    RuntimeError
        If the design model is not affine in the inputs, depends on a state outside
        :data:`DESIGN_STATES`, or an input appears earlier than V''' or h''''.
    """
    import sympy as sp

    from fahvctl.model import physics

    _, sym_derivatives = physics.symbolic({"sin": sp.sin, "cos": sp.cos, "exp": sp.exp})
    x = sp.symbols(" ".join(f"x[{i}]" for i in range(physics.N_STATES)), real=True)
    u = sp.symbols("u[0] u[1]", real=True)
    p = [sp.Symbol(f"p[{i}]", real=True) for i in range(layout.N_PARAMETERS)]
    p[layout.FLAG_FLEX_FORCES] = sp.Integer(0)
    p[layout.FLAG_ELEVATOR_LIFT_DRAG] = sp.Integer(0)

    rhs = sym_derivatives(*x, *u, p)
    design = [x[i] for i in DESIGN_STATES]
    f_full = [rhs[i] for i in DESIGN_STATES]
    for i, fi in zip(DESIGN_STATES, f_full, strict=True):
        extra = fi.free_symbols & (set(x) - set(design))
        if extra:
            raise RuntimeError(f"design-model {physics.STATE_NAMES[i]}' depends on {extra}")
    zero = {u[0]: 0, u[1]: 0}
    f0 = [fi.subs(zero) for fi in f_full]
    g = [[sp.diff(fi, uj) for fi in f_full] for uj in u]
    for g1i, g2i in zip(g[0], g[1], strict=True):
        # input vector fields free of u <=> f is affine in u (f is polynomial in u)
        if (g1i.free_symbols | g2i.free_symbols) & set(u):
            raise RuntimeError("the design model is not affine in the inputs")

    def lie(expr, field):
        return sum(sp.diff(expr, xi) * fi for xi, fi in zip(design, field, strict=True))

    def input_free(expr, label):
        for gj in g:
            if sp.expand(lie(expr, gj)) != 0:
                raise RuntimeError(f"{label} depends on the inputs: relative degree too low")

    V_dot = f0[0]
    input_free(x[0], "V'")
    input_free(V_dot, "V''")
    V_ddot = lie(V_dot, f0)
    h_dot = f0[2]
    input_free(x[2], "h'")
    input_free(h_dot, "h''")
    h_ddot = lie(h_dot, f0)
    input_free(h_ddot, "h'''")
    h_dddot = lie(h_ddot, f0)
    exprs = {
        "V_dot": V_dot,
        "V_ddot": V_ddot,
        "h_dot": h_dot,
        "h_ddot": h_ddot,
        "h_dddot": h_dddot,
        "f_V": lie(V_ddot, f0),
        "f_h": lie(h_dddot, f0),
        "b11": lie(V_ddot, g[0]),
        "b12": lie(V_ddot, g[1]),
        "b21": lie(h_dddot, g[0]),
        "b22": lie(h_dddot, g[1]),
    }
    return {"x": x, "p": p, "exprs": exprs}


def _printer():
    from sympy.printing.pycode import PythonCodePrinter

    class _Printer(PythonCodePrinter):
        """Plain ``sin``/``cos``/``exp`` (imported from math), integer powers as products."""

        def _print_Function(self, expr):
            name = type(expr).__name__
            if name in ("sin", "cos", "exp"):
                return f"{name}({self._print(expr.args[0])})"
            return super()._print_Function(expr)

        def _print_Pow(self, expr, rational=False):
            base, exp = expr.as_base_exp()
            if exp.is_Integer and 1 <= abs(int(exp)) <= 4:
                b = self.parenthesize(base, 1000)
                prod = "*".join([b] * abs(int(exp)))
                # always parenthesized: the Mul printer assumes Pow binds tighter than "/"
                return f"({prod})" if exp > 0 else f"(1.0/({prod}))"
            return super()._print_Pow(expr, rational=rational)

    return _Printer({"fully_qualified_modules": False, "standard": "python3"})


def generate_source() -> str:
    """The full text of ``fahvctl/_iolin_generated.py``.

    Returns
    -------
    str
        Python source: a numba-compiled ``io_chain_into(x, p, out)`` and nothing else.
    """
    import sympy as sp

    d = derive()
    exprs = [d["exprs"][k] for k in _OUTPUT_NAMES]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    printer = _printer()
    lines = [
        "# ruff: noqa",
        "# fmt: off",
        '"""GENERATED by ``python -m fahvctl.model.codegen`` -- do not edit.',
        "",
        "Input-output linearization of the FAHV design model, derived symbolically from",
        "fahvctl.model.physics (see fahvctl/codegen.py) with sympy " + sp.__version__ + ".",
        '"""',
        "",
        "from math import cos, exp, sin",
        "",
        "from numba import njit",
        "",
        "OUTPUT_NAMES = (" + ", ".join(f'"{n}"' for n in _OUTPUT_NAMES) + ")",
        "",
        "",
        '@njit(cache=True, error_model="numpy")',
        "def io_chain_into(x, p, out):",
        '    """Write ``OUTPUT_NAMES`` (11 values) at plant state ``x`` into ``out``."""',
    ]
    body = [f"    {sym} = {printer.doprint(expr)}" for sym, expr in subs]
    body += [f"    out[{i}] = {printer.doprint(expr)}" for i, expr in enumerate(reduced)]
    lines += _hoist_loads(body)
    lines.append("")
    return "\n".join(lines)


_ELEMENT = re.compile(r"\b([xp])\[(\d+)\]")


def _hoist_loads(body: list[str]) -> list[str]:
    """Read each element ``x[i]``, ``p[i]`` once into a local ``x_i``, ``p_i`` at the top.

    The printed expressions index ``x`` and ``p`` about 750 times; numba types and lowers every
    index separately, and the loads are a sixth of the function's first compile (measured:
    ~0.2 s of ~1.1 s, benchmarks/bench_startup.py). Only loads move: every arithmetic
    operation keeps its operands and its order, so the results are bit for bit the same.
    """
    used = sorted({(m[1], int(m[2])) for line in body for m in _ELEMENT.finditer(line)})
    loads = [f"    {name}_{i} = {name}[{i}]" for name, i in used]
    return loads + [_ELEMENT.sub(r"\1_\2", line) for line in body]


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate (default) or ``--check`` the committed module."""
    parser = argparse.ArgumentParser(prog="python -m fahvctl.model.codegen", description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    args = parser.parse_args(argv)
    text = generate_source()
    if args.check:
        current = GENERATED_PATH.read_text() if GENERATED_PATH.exists() else ""
        if current != text:
            print(
                f"{GENERATED_PATH} is stale; run python -m fahvctl.model.codegen", file=sys.stderr
            )
            return 1
        return 0
    GENERATED_PATH.write_text(text)
    print(f"wrote {GENERATED_PATH}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
