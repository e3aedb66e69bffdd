"""CasADi's scalar step rewritten to evaluate W runs at once in GCC vector lanes (AVX2: 4, AVX-512: 8).

Every scalar of the generated step becomes a vector of W doubles; each lane does the scalar
code's IEEE operations, except that sin, cos, exp and log come from glibc's libmvec (within
4 ulp of libm). Used by :mod:`blocks.compiled.kernel`.

Why rewriting CasADi's C with regular expressions is safe here. The input is not arbitrary C: it
is the body of ``casadi_f0`` that :func:`blocks.compiled.compile.generate_c` asks of CasADi for
one SX function without call nodes, which CasADi writes as straight-line code, one statement per
line, each of the forms that :data:`FORMS` names (declarations ``casadi_real a0, a1;``; input
reads ``a0=arg[0]? arg[0][3] : 0;``; output writes ``if (res[0]!=0) res[0][2]=a5;``; and
assignments ``aN=<expression of aK and constants>;``). The rewrite is a closed list: every line
must match one form whose vector meaning is that form's scalar meaning lane by lane, else
:func:`lane_source` returns None and the caller keeps the scalar kernel, which is always right. A
line no form knows (a new way of reading inputs, a call, a pointer, a loop) cannot be half
rewritten: it names ``arg``/``res``/``iw``/``w`` or a function, which the lane-by-lane fallback
refuses, or it is not an assignment. What a change of CasADi's output can cost is the SIMD
speed-up, never a wrong result; ``tests/engine/test_simd_lanes.py`` fails when CasADi stops
writing a step in these forms (so the loss is seen), and checks that each form occurs.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["simd_target", "lane_source", "statement_forms", "FORMS"]

_VECTOR_FUNCS = ("sin", "cos", "exp", "log")
_RE_DECL = re.compile(r"^\s*casadi_real\s+(a\d+(?:\s*,\s*a\d+)*)\s*;\s*$")
_RE_IN = re.compile(r"^\s*(a\d+)=arg\[(\d+)\]\? arg\[\d+\]\[(\d+)\] : 0;\s*$")
_RE_OUT = re.compile(r"^\s*if \(res\[(\d+)\]!=0\) res\[\d+\]\[(\d+)\]=(a\d+);\s*$")
_RE_FUNC = re.compile(r"^\s*(a\d+)=(" + "|".join(_VECTOR_FUNCS) + r")\((a\d+)\);\s*$")
_RE_ASSIGN = re.compile(r"^\s*(a\d+)=([^;]*);\s*$")
_RE_VAR = re.compile(r"\ba\d+\b")
_RE_BAD = re.compile(r"\b(arg|res|iw|w|casadi_f\d+)\b")
_RE_SQ = re.compile(r"^\s*(a\d+)=casadi_sq\((a\d+)\);\s*$")
_NUM = r"-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RE_CONST = re.compile(r"^\s*(a\d+)=(" + _NUM + r");\s*$")
_RE_ARITH = re.compile(r"^(?:\s|a\d+|" + _NUM + r"|[-+*/()])*$")


def simd_target() -> tuple[int, str, str] | None:
    """Lanes, libmvec name prefix and gcc flag for this CPU: AVX-512 (8 lanes), AVX2 (4) or None."""
    try:
        flags = Path("/proc/cpuinfo").read_text().split("flags", 1)[1].split("\n", 1)[0].split()
    except (OSError, IndexError):
        return None
    if "avx512f" in flags:
        return 8, "_ZGVeN8v_", "-mavx512f"
    if "avx2" in flags:
        return 4, "_ZGVdN4v_", "-mavx2"
    return None


_RE_IFZ = re.compile(r"^\((a\d+)\?(a\d+):0\)$")
_RE_NOT = re.compile(r"^\(!(a\d+)\)$")
_RE_CMP = re.compile(r"^\((a\d+)(==|!=|<=|<)(a\d+)\)$")
_RE_MINMAX = re.compile(r"^casadi_(fmax|fmin)\((a\d+),(a\d+)\)$")
_RE_FABS = re.compile(r"^casadi_fabs\((a\d+)\)$")


def _vector_op(rhs: str) -> str | None:
    """Vector form, with the scalar C semantics lane by lane, of CasADi's selection and comparison statements.

    ``c?x:0`` keeps x where c != 0 (NaN counts as true, as in C) and +0 elsewhere; comparisons give 1.0/0.0;
    fmax/fmin are those of the generated scalar code (:func:`blocks.compiled.compile.generate_c`): NaN if either operand
    is NaN (as numpy's maximum/minimum), else the larger/smaller operand.
    """
    if m := _RE_IFZ.match(rhs):
        return f"BFNN_SEL({m[1]} != 0.0, {m[2]}, (bfnn_vd){{0}})"
    if m := _RE_NOT.match(rhs):
        return f"BFNN_BOOL({m[1]} == 0.0)"
    if m := _RE_CMP.match(rhs):
        return f"BFNN_BOOL({m[1]} {m[2]} {m[3]})"
    if m := _RE_MINMAX.match(rhs):
        op = ">" if m[1] == "fmax" else "<"
        a, b = m[2], m[3]
        return (f"BFNN_SEL(({a} != {a}) | ({b} != {b}), {a} + {b}, "
                f"BFNN_SEL(({a} {op} {b}) | ({b} != {b}), {a}, {b}))")
    if m := _RE_FABS.match(rhs):
        return f"((bfnn_vd)((bfnn_vi){m[1]} & 0x7fffffffffffffffLL))"
    return None


#: The statement forms of CasADi's straight-line C that :func:`lane_source` rewrites, in the order tried.
FORMS = ("declaration", "input", "output", "vector function", "square", "constant", "arithmetic", "selection",
         "lane by lane")


def _statement(line: str, lanes: int, prefix: str, vec: str) -> tuple[str, str] | None:
    """``(form, vector statement)`` of one line of ``casadi_f0``'s body, or None for a line of no known form."""
    if m := _RE_DECL.match(line):
        return "declaration", "  bfnn_vd " + ", ".join(v.strip() for v in m.group(1).split(",")) + ";"
    if m := _RE_IN.match(line):
        return "input", f"  memcpy(&{m[1]}, arg[{m[2]}] + {m[3]} * BFNN_W, sizeof(bfnn_vd));"
    if m := _RE_OUT.match(line):
        return "output", f"  memcpy(res[{m[1]}] + {m[2]} * BFNN_W, &{m[3]}, sizeof(bfnn_vd));"
    if m := _RE_FUNC.match(line):
        return "vector function", f"  {m[1]}=(bfnn_vd){prefix}{m[2]}(({vec}){m[3]});"
    if m := _RE_SQ.match(line):
        return "square", f"  {m[1]}=({m[2]}*{m[2]});"
    if m := _RE_CONST.match(line):
        return "constant", f"  {m[1]}=(bfnn_vd){{" + ", ".join([m[2]] * lanes) + "};"
    m = _RE_ASSIGN.match(line)
    if m is None:
        return None
    if _RE_ARITH.match(m[2]) and _RE_VAR.search(m[2]):
        return "arithmetic", f"  {m[1]}={m[2]};"
    if (v := _vector_op(m[2])) is not None:
        return "selection", f"  {m[1]}={v};"
    if not _RE_BAD.search(m[2]):
        rhs = _RE_VAR.sub(lambda v: f"{v.group(0)}[l]", m[2])
        return "lane by lane", f"  for (l=0; l<BFNN_W; ++l) {m[1]}[l]={rhs};"
    return None


def statement_forms(c_src: str) -> list[str] | None:
    """The form of each statement of ``casadi_f0`` in ``c_src`` (None if one has no known form, or no step)."""
    body = _body(c_src)
    if body is None:
        return None
    forms = [_statement(line, 4, "", "") for line in body]
    return None if any(f is None for f in forms) else [f[0] for f in forms]


def _body(c_src: str) -> list[str] | None:
    """The statements of the single generated function ``casadi_f0`` (comments, blanks and return left out)."""
    start = c_src.find("static int casadi_f0(")
    if start < 0 or c_src.find("static int casadi_f1(") >= 0:
        return None
    end = c_src.find("\n}\n", start)
    lines = c_src[c_src.find("{", start) + 1:end].splitlines()
    return [ln for ln in lines if ln.strip() and not ln.strip().startswith("/*") and ln.strip() != "return 0;"]


def lane_source(c_src: str, target: tuple[int, str, str]) -> str | None:
    """Rewrite CasADi's scalar ``casadi_f0`` of the step as ``bfnn_lanes`` on W runs at once.

    Every scalar ``aN`` becomes a GCC vector of W doubles. Statements of plain arithmetic (+ - * / on
    variables and constants) stay as they are, now on vectors; sin, cos, exp and log call glibc's vector
    versions (libmvec, within 4 ulp of the scalar ones); any other statement (fmax, comparisons,
    if_else, other functions) runs lane by lane with the scalar expression. Each lane thus does the
    scalar kernel's IEEE operations. Returns None for a body with a statement of another form (the
    caller then keeps the scalar kernel).
    """
    lanes, prefix, _ = target
    body = _body(c_src)
    if body is None:
        return None
    vec = "__m512d" if lanes == 8 else "__m256d"
    out = ["static void bfnn_lanes(const double* const* arg, double* const* res) {", "  int l;"]
    for line in body:
        st = _statement(line, lanes, prefix, vec)
        if st is None:
            return None
        out.append(st[1])
    out.append("}")
    head = [f"#define BFNN_W {lanes}", "#include <immintrin.h>", "#include <string.h>",
            f"typedef double bfnn_vd __attribute__((vector_size({8 * lanes})));",
            f"typedef long long bfnn_vi __attribute__((vector_size({8 * lanes})));",
            "#define BFNN_SEL(m, x, y) ((bfnn_vd)((((bfnn_vi)(x)) & (m)) | (((bfnn_vi)(y)) & ~(m))))",
            "#define BFNN_BOOL(m) (__builtin_convertvector(-(m), bfnn_vd))"]
    head += [f"{vec} {prefix}{f}({vec});" for f in _VECTOR_FUNCS]
    return "\n".join(head + out) + "\n"
