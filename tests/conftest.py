"""Shared test settings: headless plotting, a per-session cache for compiled functions, Ctrl-C delivered."""

import os
import signal

os.environ.setdefault("MPLBACKEND", "Agg")

# A suite started where Ctrl-C is ignored (a background job of a non-interactive shell, nohup, `make bench &`)
# passes the ignore on to every child process, and Python then installs no KeyboardInterrupt handler: the
# tests that press Ctrl-C on a run would see nothing. A handled signal is reset to the default at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_configure(config):
    # compiled fused functions and FMUs go to a cache inside the build tree, not the user's home
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    os.environ.setdefault("BFNN_CACHE", os.path.join(root, ".cache", "compiled"))
