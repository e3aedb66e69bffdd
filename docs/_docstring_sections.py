"""The block sections of the docstrings (``Ports``, ``Events``, ``Class Attributes``) on the site.

numpydoc knows only its own sections; these are taken out of the docstring before numpydoc reads it and
put back after it, as a rubric with one item per entry. A one-paragraph form (``Ports: u : input, ...``)
is taken out too (numpydoc would read it as part of the last parameter) and put back as a paragraph.
"""

from __future__ import annotations

import re

SECTIONS = ("Ports", "Events", "Class Attributes")
_taken: dict[str, list[tuple[str, list[str]]]] = {}


def take(app, what, name, obj, options, lines):
    kept, found, i = [], [], 0
    while i < len(lines):
        if (lines[i].strip() in SECTIONS and i + 1 < len(lines)
                and re.fullmatch(r"\s*-{3,}\s*", lines[i + 1])):
            title, body, i = lines[i].strip(), [], i + 2
            while i < len(lines) and not (i + 1 < len(lines) and lines[i].strip()
                                          and re.fullmatch(r"\s*-{3,}\s*", lines[i + 1])):
                body.append(lines[i])
                i += 1
            found.append((title, body))
        elif re.match(r"(Ports|Events):\s", lines[i]):
            title, rest = lines[i].split(":", 1)
            body, i = [rest.strip()], i + 1
            while i < len(lines) and lines[i].strip() and not (i + 1 < len(lines)
                                                              and re.fullmatch(r"\s*-{3,}\s*", lines[i + 1])):
                body.append(lines[i].strip())
                i += 1
            found.append((title, [" ".join(body)], True))
        else:
            kept.append(lines[i])
            i += 1
    if found:
        lines[:] = kept
        _taken[name] = found


def put_back(app, what, name, obj, options, lines):
    for title, body, *paragraph in _taken.pop(name, []):
        if paragraph:
            lines += ["", f".. rubric:: {title}", "", *body, ""]
            continue
        items: list[str] = []
        for line in body:
            if not line.strip():
                continue
            if line.startswith((" ", "\t")) and items:   # a continuation of the entry above
                items[-1] += " " + line.strip()
            else:
                items.append(line.strip())
        lines += ["", f".. rubric:: {title}", ""] + [f"- {item}" for item in items] + [""]


def setup(app):
    app.connect("autodoc-process-docstring", take, priority=100)      # before numpydoc (500)
    app.connect("autodoc-process-docstring", put_back, priority=900)  # after it
    return {"parallel_read_safe": True}
