"""Hand-written C for named CasADi functions in generated code, and removal of what nothing calls.

CasADi's expressions have no loop of run-time length: a function over "the first ``count`` slots" is a
switch with one straight-line case per count, or a masked expression over every slot. Its C can be
better written by hand, as loops to ``count``. A library registers such a body under the CasADi
function's name (:func:`register`); the CasADi function stays what every symbolic use sees (AD,
linearization, the symbolic checks, numeric evaluation through CasADi), and only the generated C of the
compiled kernels (:func:`apply`) runs the registered body in its place. The body must compute what the
CasADi function computes, operation for operation where results are to agree bit for bit; its test
compares the two.

:func:`apply` also drops the generated functions that nothing calls any more (a replaced switch's
cases), so the compiler never sees them.

>>> register("twice", "  if (res[0]) res[0][0] = 2. * arg[0][0];\\n  return 0;\\n")
>>> src = ("/* twice:(i0)->(o0) */\\n"
...        "static int casadi_f1(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {\\n"
...        "  return casadi_f2(arg, res, iw, w, mem);\\n}\\n\\n"
...        "static int casadi_f2(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {\\n"
...        "  res[0][0] = arg[0][0] + arg[0][0];\\n  return 0;\\n}\\n\\n"
...        "int f(const casadi_real** arg, casadi_real** res) { return casadi_f1(arg, res, 0, 0, 0); }\\n")
>>> out = apply(src)
>>> "2. * arg[0][0]" in out, "casadi_f2" in out
(True, False)
"""

from __future__ import annotations

import re

__all__ = ["register", "apply", "registered"]

_BODIES: dict[str, str] = {}

# a generated function: CasADi's comment naming it, its signature, its body up to the closing brace at column 0
_DEFINITION = re.compile(
    r"(?:/\* (?P<name>[A-Za-z_][A-Za-z0-9_]*):\([^\n]*\*/\n)?"
    r"(?P<head>static int (?P<sym>casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) \{\n)(?P<body>.*?)\n\}\n", re.S)
_CALL = re.compile(r"\b(casadi_f\d+)\(")


def register(name: str, body: str) -> None:
    """C statements to run as the body of the generated function of CasADi function ``name``.

    Parameters
    ----------
    name : str
        The CasADi function's name (unique to what it computes: a layout's sizes belong in it).
    body : str
        The statements, in CasADi's calling convention: ``const casadi_real** arg``, ``casadi_real** res``
        (a null ``arg[i]`` is an input of zeros, a null ``res[i]`` an output not wanted), ``casadi_int* iw``,
        ``casadi_real* w`` (no more work than the CasADi function declares) and ``int mem``; returns 0.
    """
    _BODIES[name] = body


def registered(name: str) -> bool:
    """Whether a body is registered for ``name``."""
    return name in _BODIES


def apply(source: str) -> str:
    """``source`` (CasADi-generated C) with the registered bodies in place and unreachable functions removed."""
    defs = list(_DEFINITION.finditer(source))
    if not defs:
        return source
    bodies = {}
    for d in defs:
        name = d.group("name")
        bodies[d.group("sym")] = _BODIES[name] if name in _BODIES else d.group("body") + "\n"
    # reachable from everything that is not a generated function (entry points, the driver, helpers)
    outside = _outside(source, defs)
    reached: set[str] = set()
    todo = [s for s in _CALL.findall(outside) if s in bodies]
    while todo:
        sym = todo.pop()
        if sym in reached:
            continue
        reached.add(sym)
        todo.extend(s for s in _CALL.findall(bodies[sym]) if s in bodies and s not in reached)
    out, pos = [], 0
    for d in defs:
        out.append(source[pos:d.start()])
        sym = d.group("sym")
        if sym in reached:
            comment = d.group(0)[:d.start("head") - d.start()]
            out.append(f"{comment}{d.group('head')}{bodies[sym]}}}\n")
        pos = d.end()
    out.append(source[pos:])
    return "".join(out)


def _outside(source: str, defs: list) -> str:
    """The text of ``source`` outside the generated function definitions ``defs``."""
    parts, pos = [], 0
    for d in defs:
        parts.append(source[pos:d.start()])
        pos = d.end()
    parts.append(source[pos:])
    return "".join(parts)
