"""CasADi-generated C split into translation units that compile in parallel.

A large generated loop (the paper's: 386 functions, 0.76 MB of C) compiles in one ``cc`` process on
one core, although its functions are independent: split over the cores, the wall time of the
compile divides by about their number. The split is textual and relies only on the layout
CasADi's code generator writes: a prelude of macros, constants and helpers, then the
``static int casadi_fN(...)`` functions, then the exported entry points (and the driver code
appended to them). Every unit gets the prelude (helpers made ``static`` outside the first unit,
so that no symbol is defined twice), hidden-visibility prototypes of every ``casadi_fN``, and a
share of the functions, balanced by size; the exported entry points go to the first unit.

The functions become hidden (not static) symbols, so a call across units is not inlined; the
generated functions call each other through pointers to argument arrays anyway, and the
measured run time of the paper loop does not change (the benchmarks page, "Compile latency").

>>> src = (
...     "#include <math.h>\\n"
...     "void casadi_clear(double* x, int n) { for (int i = 0; i < n; ++i) x[i] = 0; }\\n"
...     + "".join(f"static int casadi_f{k}(const double** arg, double** res, long long* iw, double* w, int mem) {{\\n"
...               f"  res[0][0] = arg[0][0] + {k};\\n  return 0;\\n}}\\n" for k in range(4))
...     + "CASADI_SYMBOL_EXPORT int f(const double** arg, double** res) { return casadi_f3(arg, res, 0, 0, 0); }\\n")
>>> units = split_units(src, 2)
>>> len(units), sum(u.count("res[0][0] = arg[0][0]") for u in units)
(2, 4)
>>> "CASADI_SYMBOL_EXPORT int f(" in units[0], "CASADI_SYMBOL_EXPORT" in units[1]
(True, False)
>>> "static void casadi_clear" in units[1]
True
"""

from __future__ import annotations

import re

__all__ = ["split_units"]

_FUNCTION = re.compile(r"static int (casadi_f\d+)\(")
_EXPORT = re.compile(r"CASADI_SYMBOL_EXPORT\b")
_HIDDEN = '__attribute__((visibility("hidden")))'


def _items(source: str) -> list[tuple[str, str]] | None:
    """The top-level items of the source as ``(kind, text)``; None where its braces do not parse.

    Kinds: ``"function"`` (a ``static int casadi_fN`` definition), ``"export"`` (a definition of an
    exported entry point), ``"helper"`` (another non-static function definition) and ``"other"``
    (preprocessor lines, comments, constants, declarations, static functions).
    """
    items: list[tuple[str, str]] = []
    cur: list[str] = []
    depth = 0
    for line in source.splitlines(keepends=True):
        s = line.strip()
        if depth == 0 and not cur and (s == 'extern "C" {' or s.startswith('} /* extern "C"')):
            items.append(("other", line))
            continue
        cur.append(line)
        depth += line.count("{") - line.count("}")
        if depth < 0:
            return None
        if depth:
            continue
        text = "".join(cur)
        if "{" not in text and text.count("(") > text.count(")"):
            continue  # a declaration over several lines
        cur = []
        head = text.lstrip()
        before = head.split("{", 1)[0]
        if _FUNCTION.match(head):
            kind = "function"
        elif "{" not in text:
            kind = "other"
        elif _EXPORT.match(head):
            kind = "export"
        elif "(" in before and "=" not in before and not head.startswith(("static", "#", "/*", "{")):
            kind = "helper"
        else:
            kind = "other"
        items.append((kind, text))
    if depth or "".join(cur).strip():
        return None
    return items


def split_units(source: str, n: int) -> list[str] | None:
    """``source`` as ``n`` translation units that link into the same library, or None.

    None when the source does not have CasADi's layout (braces that do not parse) or has too few
    functions to share (fewer than ``2 n``): compile it whole then.

    Parameters
    ----------
    source : str
        C source written by CasADi's code generator (with any code appended after it).
    n : int
        Number of units, >= 2.

    Returns
    -------
    list of str or None
        The units; the first holds every exported definition.
    """
    items = _items(source)
    if items is None or n < 2:
        return None
    functions = [i for i, (kind, _) in enumerate(items) if kind == "function"]
    if len(functions) < 2 * n:
        return None
    prototypes = []
    for i in functions:
        head = items[i][1].lstrip().split("{", 1)[0].strip()
        prototypes.append(f"{_HIDDEN} {head[len('static '):]};\n")
    owner: dict[int, int] = {}
    load = [0] * n
    for i in sorted(functions, key=lambda i: -len(items[i][1])):  # largest first, to the lightest unit
        unit = min(range(n), key=load.__getitem__)
        owner[i] = unit
        load[unit] += len(items[i][1])
    units = []
    for unit in range(n):
        out: list[str] = []
        for i, (kind, text) in enumerate(items):
            if i == functions[0]:
                out.extend(prototypes)
            if kind == "function":
                if owner[i] == unit:
                    out.append(f"{_HIDDEN} {text.lstrip()[len('static '):]}")
            elif kind == "export":
                if unit == 0:
                    out.append(text)
            elif kind == "helper" and unit:
                out.append(f"static {text.lstrip()}")
            else:
                out.append(text)
        units.append("".join(out))
    return units
