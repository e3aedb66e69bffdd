"""Hooks of the executed gallery, named by strings in ``conf.py`` so that Sphinx can cache its configuration.

The examples write their PNG figures into the folder given as their first argument; ``reset_argv`` gives
each its own folder under ``docs/_build/gallery``, and ``png_files`` turns the files each code block wrote into the page's images.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

OUT = Path(__file__).parent / "_build" / "gallery"


def reset_argv(gallery_conf, script_vars):
    # relative to the example's folder, its working directory while it runs, so that what it prints names no
    # machine path
    src = Path(script_vars["src_file"])
    return [os.path.relpath(OUT / src.stem, start=src.parent)]


class _PngFiles:
    def __init__(self) -> None:
        self.seen: set[Path] = set()

    def __call__(self, block, block_vars, gallery_conf):
        from sphinx_gallery.scrapers import figure_rst
        paths = []
        for png in sorted(OUT.rglob("*.png")):
            if png in self.seen:
                continue
            self.seen.add(png)
            target = next(block_vars["image_path_iterator"])
            shutil.copyfile(png, target)
            paths.append(target)
        return figure_rst(paths, gallery_conf["src_dir"])


png_files = _PngFiles()
