"""Docs that are checked: docstring examples run, and every public parameter is documented.

In the spirit of python-control's ``docstrings_test.py``: for every public function, class and
public method reachable from the packages' ``__all__``, each parameter of its signature must be
named in the numpydoc ``Parameters`` (or ``Other Parameters``; ``Attributes`` for dataclass fields)
section of its docstring (for a class, the class docstring documents ``__init__``'s parameters).
``ctx``, the one argument of the block callbacks, is documented once by :class:`blocks.Block`.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil
import re

import pytest

PACKAGES = ("blocks", "fmu", "bfnn_blocks")


def _modules():
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        yield pkg_name
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg_name + "."):
            yield info.name


MODULES = sorted(set(_modules()))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    """Every ``>>>`` example in the package runs and prints what it shows (``+SKIP`` marks the ones
    that need files a reader supplies)."""
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    # as a reader runs them: the module's own names, plus numpy and the packages imported as usual
    globs = {"np": __import__("numpy"), **{p: importlib.import_module(p) for p in PACKAGES}, **vars(module)}
    tests = [t for t in finder.find(module, name, globs=globs) if t.examples]
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} docstring example(s) of {name} failed (see the output above)"


_SECTION = re.compile(r"^\s*(Parameters|Other Parameters|Attributes)\s*\n\s*-{3,}\s*\n(.*?)(?=^\s*\S[^\n]*\n\s*-{3,}\s*\n|\Z)",
                      re.M | re.S)
_ENTRY = re.compile(r"^\s*(\*{0,2}[A-Za-z_][\w]*(?:\s*,\s*\*{0,2}[A-Za-z_][\w]*)*)\s*(?::|$)", re.M)


def documented_parameters(doc: str | None) -> set[str]:
    """Names listed in the numpydoc parameter sections of ``doc``."""
    names: set[str] = set()
    for m in _SECTION.finditer(inspect.cleandoc(doc or "") + "\n"):
        body = m.group(2)
        indent = min((len(ln) - len(ln.lstrip()) for ln in body.splitlines() if ln.strip()), default=0)
        for line in body.splitlines():
            if line.strip() and len(line) - len(line.lstrip()) == indent:
                e = _ENTRY.match(line)
                if e:
                    names.update(n.strip().lstrip("*") for n in e.group(1).split(","))
    return names


def _public_callables():
    seen = set()
    for pkg_name in PACKAGES + ("blocks.library",):
        pkg = importlib.import_module(pkg_name)
        for attr in getattr(pkg, "__all__", []):
            obj = getattr(pkg, attr)
            if id(obj) in seen or inspect.ismodule(obj):
                continue
            seen.add(id(obj))
            if inspect.isclass(obj):
                if "__init__" in vars(obj):  # an inherited constructor is documented where it is defined
                    yield f"{pkg_name}.{attr}", obj, obj.__init__, obj.__doc__
                for mname, member in vars(obj).items():
                    if mname.startswith("_") or not inspect.isfunction(member):
                        continue
                    yield f"{pkg_name}.{attr}.{mname}", member, member, member.__doc__
            elif callable(obj):
                yield f"{pkg_name}.{attr}", obj, obj, obj.__doc__


def _undocumented(fn, doc) -> list[str]:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return []
    # ``ctx`` is the block contract's one argument, documented once by :class:`blocks.Block`
    skip = {"self", "cls", "ctx"}
    # ``**unknown`` only collects keywords to reject them with a suggestion (the python-control convention)
    params = [p for p in sig.parameters.values() if p.name not in skip and not p.name.startswith("_")
              and not (p.kind is p.VAR_KEYWORD and p.name == "unknown")]
    if fn is object.__init__ or not params:
        return []
    have = documented_parameters(doc)
    return [p.name for p in params if p.name not in have]


#: Public names whose parameters are not yet all documented. Empty: every public parameter is documented,
#: and it stays so (a new public name is checked like the others). Should a name ever have to be listed here,
#: the test below fails as soon as it is documented, so the set only shrinks.
KNOWN_GAPS: set[str] = set()

CALLABLES = sorted(_public_callables(), key=lambda c: c[0])


@pytest.mark.parametrize("qualname, obj, fn, doc", CALLABLES, ids=[c[0] for c in CALLABLES])
def test_public_parameters_are_documented(qualname, obj, fn, doc):
    missing = _undocumented(fn, doc)
    if qualname in KNOWN_GAPS:
        assert missing, f"{qualname} is documented now: remove it from KNOWN_GAPS"
        pytest.xfail(f"known gap: {missing}")
    assert not missing, f"{qualname}: parameter(s) {missing} not in the docstring's Parameters section"


def test_the_parameter_parser_reads_numpydoc():
    doc = """Summary.

    Parameters
    ----------
    a : float
        First [m].
    b, c : int
        Two at once.
    **kwargs
        Rejected.

    Returns
    -------
    x : float
    """
    assert documented_parameters(doc) == {"a", "b", "c", "kwargs"}


def test_an_undocumented_parameter_is_found():
    def f(a, b, *, c=1, _private=None, **unknown):
        """Summary.

        Parameters
        ----------
        a : float
            Documented [m].
        """
    assert _undocumented(f, f.__doc__) == ["b", "c"]


def test_known_gaps_name_existing_callables():
    stale = KNOWN_GAPS - {c[0] for c in CALLABLES}
    assert not stale, f"KNOWN_GAPS names that no longer exist (remove them): {sorted(stale)}"
