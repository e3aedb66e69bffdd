"""``bfnn sweep``: sweep the wall stiffness k_w and the adaptation gain Gamma, locally or on a Dask cluster.

Writes ``sweep.csv`` (one row per run: parameters, metrics, status, error text, runtime) and
``sweep.png`` (the metrics against the swept parameter) into ``--out``.

Value lists: ``100:10000:log:64`` (64 log-spaced values), ``0.5:2:lin:4`` (linear), ``200,1000,5000``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from blocks.errors import ParameterError
from blocks.files import atomic_write, ensure_folder

from .main import positive_int

__all__ = ["add_arguments", "run", "parse_values", "paper_factory", "paper_sweep_metrics", "PAPER_RECORD"]

PAPER_RECORD = ["arm.x", "arm.q", "traj.x_d", "imp.x_r", "wall.f", "ctrl.tau_x", "blf.z1",
                "est_D.nodes", "est_C.nodes", "est_G.nodes"]
PAPER_PLOT = ["contact_force_peak_N", "contact_rms_xr_mm", "free_rms_mm", "max_abs_z1_x", "max_abs_z1_y",
              "torque_peak_Nm_1"]


def parse_values(text: str) -> list[float]:
    """``"a:b:log:n"``, ``"a:b:lin:n"`` (or ``"a:b:n"``), ``"v1,v2,..."`` or ``"v"`` -> list of floats.

    Raises
    ------
    argparse.ArgumentTypeError
        With the accepted forms, for anything else.
    """
    forms = "give 'start:stop:log:n', 'start:stop:lin:n' or a list 'v1,v2,...'"
    parts = text.split(":")
    try:
        if len(parts) == 1:
            values = [float(v) for v in text.split(",") if v.strip()]
        elif len(parts) in (3, 4):
            a, b = float(parts[0]), float(parts[1])
            kind = parts[2] if len(parts) == 4 else "lin"
            n = int(parts[-1])
            if n < 1:
                raise argparse.ArgumentTypeError(f"'{text}': the number of values must be >= 1")
            if kind == "log":
                if a <= 0 or b <= 0:
                    raise argparse.ArgumentTypeError(f"'{text}': a log range needs positive bounds")
                values = np.geomspace(a, b, n).tolist()
            elif kind == "lin":
                values = np.linspace(a, b, n).tolist()
            else:
                raise argparse.ArgumentTypeError(f"'{text}': spacing must be 'log' or 'lin', got '{kind}'; {forms}")
        else:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"cannot read '{text}' as values; {forms}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"'{text}': values must be finite numbers; {forms}")
    return values


def paper_factory(**overrides: Any):
    """:func:`bfnn_blocks.paper_diagram` (module-level, so worker processes can receive it)."""
    from ..diagram import paper_diagram
    return paper_diagram(**overrides)


def paper_sweep_metrics(res) -> dict[str, float]:
    """The Section IV figures of merit of :func:`bfnn_blocks.scenario.metrics.paper_metrics`, as flat floats.

    Vector entries get suffixes (``max_abs_z1_x``, ``torque_peak_Nm_1``, ``nodes_final_D``); an entry the
    run has no value for (no contact phase, for instance) is NaN.
    """
    from ..arm_model import TABLE_I
    from ..diagram import PAPER_DEFAULTS
    from ..scenario.metrics import paper_metrics
    p = res.params
    params = {**PAPER_DEFAULTS, "x_w": p["wall.x_w"], "mu": p["blf.mu"], **{k: p[f"arm.{k}"] for k in TABLE_I}}
    out: dict[str, float] = {}
    for key, value in paper_metrics(res, params).items():
        if key == "mu":
            continue
        if isinstance(value, dict):
            for k, v in value.items():
                out[f"{key}_{k}"] = math.nan if v is None else float(v)
        elif isinstance(value, (list, tuple)):
            names = "xy" if key.startswith("max_abs_z1") else [str(i + 1) for i in range(len(value))]
            if key == "contact_impulse_Ns":
                out["contact_impulse_first_Ns"] = float(value[0]) if value else math.nan
                continue
            for n, v in zip(names, value):
                out[f"{key}_{n}"] = float(v)
        else:
            out[key] = math.nan if value is None else float(value)
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--kw", type=parse_values, default=None, metavar="VALUES",
                   help="wall stiffness k_w [N/m]: 'start:stop:log:n', 'start:stop:lin:n' or 'v1,v2,...'")
    p.add_argument("--gamma", type=parse_values, default=None, metavar="VALUES",
                   help="adaptation gain Gamma of (26), same forms (sets every estimator's Gamma)")
    p.add_argument("--t-final", type=float, default=20.0, help="simulated time per run [s] (default 20)")
    p.add_argument("--dt", type=float, default=1e-3, help="RK4 step [s] (default 1e-3)")
    p.add_argument("--executor", choices=("auto", "batch", "serial", "processes", "dask"), default="auto",
                   help="where runs go; auto: dask with --scheduler, processes with --workers, else batch "
                        "(one compiled kernel for all runs)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="local worker processes (threads for the batch path); default: CPU count")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="a running Dask scheduler; its workers need bfnn-cosim installed")
    p.add_argument("--connect-timeout", type=float, default=15.0,
                   help="seconds to wait for --scheduler (default 15)")
    p.add_argument("--fused", action="store_true", help="serial/processes/dask runs use the compiled fused path")
    p.add_argument("--diagram", default="paper", metavar="paper|MODULE:FACTORY",
                   help="the diagram factory (default: bfnn_blocks.paper_diagram)")
    p.add_argument("--metrics", default=None, metavar="MODULE:FUNCTION",
                   help="metrics(result) -> dict of floats (default: the paper's figures of merit)")
    p.add_argument("--record", default=None, help="comma-separated signals the metrics need (custom --diagram)")
    p.add_argument("--out", required=True, help="output folder for sweep.csv and sweep.png")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _load(spec: str, what: str) -> Callable[..., Any]:
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ParameterError(f"--{what} must be MODULE:NAME (e.g. mypkg.models:build), got '{spec}'", parameter=what)
    try:
        obj = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ParameterError(f"--{what} '{spec}' cannot be loaded: {e}", parameter=what) from None
    if not callable(obj):
        raise ParameterError(f"--{what} '{spec}' is not callable", parameter=what)
    return obj


def _gamma_paths(diagram) -> list[str]:
    from blocks.context import layout_of
    paths = [p for p in layout_of(diagram).param_paths() if p.rsplit(".", 1)[-1] == "Gamma"]
    if not paths:
        raise ParameterError("--gamma: the diagram has no parameter named 'Gamma' (the paper diagram in BFNN mode "
                             "has est_D.Gamma, est_C.Gamma, est_G.Gamma)", parameter="gamma")
    return paths


def run(args: argparse.Namespace) -> int:
    from blocks.sweeps.executors import sweep
    if args.kw is None and args.gamma is None:
        raise ParameterError("bfnn sweep: give --kw and/or --gamma values to sweep", parameter="kw")
    if args.diagram == "paper":
        factory, metrics, record, plot = paper_factory, paper_sweep_metrics, PAPER_RECORD, PAPER_PLOT
    else:
        factory = _load(args.diagram, "diagram")
        if args.metrics is None:
            raise ParameterError("--metrics MODULE:FUNCTION is needed with a custom --diagram", parameter="metrics")
        metrics, record, plot = None, None, None
    if args.metrics is not None:
        metrics = _load(args.metrics, "metrics")
        plot = None
    if args.record:
        record = [s.strip() for s in args.record.split(",") if s.strip()]
    from blocks.sweeps.executors import sweep_diagram
    probe = sweep_diagram(factory, {})  # the diagram the sweep itself reuses in this process
    grid: dict[str, list[float]] = {}
    links: dict[str, list[str]] = {}
    if args.kw is not None:
        from blocks.context import layout_of
        if "wall.k_w" not in layout_of(probe).param_paths():
            raise ParameterError("--kw: the diagram has no parameter 'wall.k_w'", parameter="kw")
        grid["k_w"], links["k_w"] = args.kw, ["wall.k_w"]
    if args.gamma is not None:
        grid["gamma"], links["gamma"] = args.gamma, _gamma_paths(probe)
    executor: Any = args.executor
    client = None
    if executor == "auto":
        executor = "dask" if args.scheduler else "processes" if args.workers else "batch"
    if executor == "dask":
        try:
            import distributed
        except ImportError:
            print("bfnn sweep: the dask executor needs Dask, an optional extra: pip install 'bfnn-cosim[dask]'",
                  file=sys.stderr)
            return 2
        if args.scheduler:
            try:
                client = distributed.Client(args.scheduler, timeout=f"{args.connect_timeout}s")
            except (OSError, TimeoutError) as e:
                print(f"bfnn sweep: cannot reach the Dask scheduler {args.scheduler}: {e}", file=sys.stderr)
                return 2
        else:
            cluster = distributed.LocalCluster(n_workers=args.workers or os.cpu_count() or 1, threads_per_worker=1,
                                               processes=True, host="127.0.0.1", dashboard_address=None)
            client = distributed.Client(cluster)
        executor = client
    elif executor == "serial":
        executor = None
    sim: dict[str, Any] = {"dt": args.dt}
    if record is not None:
        sim["record"] = record
    if args.fused and executor != "batch":
        sim["fused"] = True
    out = ensure_folder(args.out)
    n = int(np.prod([len(v) for v in grid.values()]))
    label = executor if isinstance(executor, str) else "serial" if executor is None else "dask"
    print(f"bfnn sweep: {n} runs of {args.t_final:g} s on {label}")
    t0 = time.perf_counter()
    try:
        table = sweep(factory, grid, metrics=metrics, t_final=args.t_final, executor=executor, workers=args.workers,
                      out=out / "sweep.csv", progress=not args.no_progress, simulate_kwargs=sim, links=links)
    finally:
        if client is not None:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None and not args.scheduler:
                cluster.close()
    wall = time.perf_counter() - t0
    x = "k_w" if "k_w" in grid else "gamma"
    group = "gamma" if x == "k_w" and "gamma" in grid else None
    names = [m for m in (plot or table.metric_names) if m in table.metric_names] or table.metric_names
    if table.ok and names:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig = table.plot(x, names, group=group)
        atomic_write(out / "sweep.png", lambda fh: fig.savefig(fh, format="png", dpi=120))
        plt.close(fig)
    print(f"{len(table.ok)} ok, {len(table.failed)} failed, {wall:.2f} s; table {out / 'sweep.csv'}"
          + (f", plot {out / 'sweep.png'}" if table.ok and names else ""))
    for r in table.failed[:5]:
        print(f"  run {r['run']} ({', '.join(f'{k}={r[k]:g}' for k in grid)}): {r['error'][:200]}")
    return 0 if table.ok else 1
