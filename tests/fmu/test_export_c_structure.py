"""The FMI wrappers are written from one table: every function of the standard is defined, each one opens
with BEGIN naming itself (its legal states come from its MASK_ entry, or MASK_UNSUPPORTED) and leaves only
through END (the standard's error policy in one place); the FMU-state functions exist once, in state.c.

Truths: the standard's own headers (which functions FMI 2.0 / 3.0 has) and the C preprocessor's expansion of
the sources shipped in an exported FMU (what the compiler actually sees), not the macros as written.
The behaviour of the table (a call refused in a wrong state, the error state) is in test_export_runtime.py.
"""

from __future__ import annotations

import re
import subprocess

import pytest

#: functions that run before an instance exists or without one: nothing to check the state of
NO_INSTANCE = {"GetVersion", "GetTypesPlatform", "Instantiate", "InstantiateModelExchange",
               "InstantiateCoSimulation", "InstantiateScheduledExecution", "FreeInstance"}
STATE_FUNCTIONS = ("bfnn_get_fmu_state", "bfnn_set_fmu_state", "bfnn_free_fmu_state", "bfnn_serialized_size",
                   "bfnn_serialize", "bfnn_deserialize")


def _standard_functions(src, v: int) -> set[str]:
    header = (src / f"fmi{v}Functions.h").read_text()
    return set(re.findall(rf"^\s*FMI{v}_Export\s+fmi{v}\w+TYPE\s+(fmi{v}\w+)\s*;", header, re.M))


def _definitions(code: str, v: int) -> dict[str, str]:
    """``{name: body}`` of every function definition ``fmiN...(...) {`` in preprocessed code."""
    out = {}
    for m in re.finditer(rf"\b(fmi{v}[A-Z]\w*)\s*\(([^;{{}}]*)\)\s*\{{", code):
        depth, i = 1, m.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(code[i], 0)
            i += 1
        out[m.group(1)] = code[m.end():i - 1]
    return out


def _preprocessed(src, name: str) -> str:
    proc = subprocess.run(["cc", "-E", "-P", "-I", str(src), str(src / name)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@pytest.mark.parametrize("v", [2, 3])
def test_every_fmi_function_opens_with_begin_and_leaves_through_end(exported_fmus, v):
    src = exported_fmus[f"fmi{v}"][1] / "sources"
    standard = _standard_functions(src, v)
    assert len(standard) > (40 if v == 2 else 70)          # the headers were read
    defs = _definitions(_preprocessed(src, f"fmi{v}.c"), v)
    assert standard <= set(defs), f"FMI {v} functions not defined: {sorted(standard - set(defs))}"
    checked = 0
    for name in sorted(standard):
        if name[4:] in NO_INSTANCE:
            continue
        body = defs[name]
        begin = re.findall(r'bfnn_begin\(&w->core, .*?, "(\w+)"\)', body)
        assert begin == [name], f"{name}: BEGIN names {begin}, not the function itself"
        returns = re.findall(r"\breturn\b([^;]*);", body)
        # the NULL instance (no core to log to), then every exit through bfnn_end
        assert returns[0].strip() == f"fmi{v}Error", f"{name}: first return is {returns[0]!r}"
        stray = [r.strip() for r in returns[1:] if "bfnn_end(&w->core" not in r]
        assert not stray, f"{name}: returns bypass END (the error policy): {stray}"
        checked += 1
    assert checked >= len(standard) - len(NO_INSTANCE)


def test_the_fmu_state_functions_are_written_once_for_both_versions(exported_fmus):
    src = exported_fmus["fmi2"][1] / "sources"
    sources = {p.name: p.read_text() for p in src.glob("*.c")}
    sources.update({p.name: p.read_text() for p in (exported_fmus["fmi3"][1] / "sources").glob("fmi3.c")})
    for fn in STATE_FUNCTIONS:
        defined = [n for n, text in sources.items() if re.search(rf"^int {fn}\(", text, re.M)]
        assert defined == ["state.c"], f"{fn} defined in {defined}"
        for wrapper in ("fmi2.c", "fmi3.c"):
            assert re.search(rf"\b{fn}\(&w->core", sources[wrapper]), f"{wrapper} does not call {fn}"
    for wrapper in ("fmi2.c", "fmi3.c"):
        assert "memcpy" not in sources[wrapper] and "BfnnStateHeader" not in sources[wrapper]
