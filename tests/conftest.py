"""Shared test settings: headless plotting, a per-session cache for compiled functions."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    # compiled fused functions and FMUs go to a cache inside the build tree, not the user's home
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    os.environ.setdefault("BFNN_CACHE", os.path.join(root, ".cache", "compiled"))
