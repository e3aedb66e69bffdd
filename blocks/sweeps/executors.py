"""Parameter sweeps: one table row per run, serially, on local processes, on Dask, or as one compiled batch.

:func:`sweep` runs ``blocks.simulate`` once per grid point and reduces each
result to a few numbers with the caller's ``metrics``. A run that raises (a
``ParameterError``, a ``NonFiniteError`` of a diverging run, a barrier's
``TerminalEventError``...) becomes a row with status ``"error"`` and the error
text; the other runs go on. Each worker process builds a diagram once per
distinct set of factory arguments and reuses it (FMU blocks are reset by the
simulator's start hook, not extracted again), so a sweep over parameter paths
such as ``"wall.k_w"`` builds one diagram per worker.

Executors give identical metrics for the same grid: serial, ``"processes"``
and a Dask client run the same code on the same inputs (bit-identical);
``"batch"`` runs the fused-path arithmetic compiled to C (:mod:`blocks.compiled.kernel_runs`,
SIMD lanes where the CPU has them), which agrees with the interpreted path to
rounding: "identical" there means equal to 1e-9 relative, which the tests check
(observed: 2e-14 on the arm-wall-pd metrics).

Example (an existing Dask scheduler; its workers need bfnn-cosim installed and
the factory and metrics importable, i.e. module-level functions of an installed
module)::

    from distributed import Client
    import blocks, mymodels
    client = Client("tcp://scheduler-host:8786")
    table = blocks.sweep(mymodels.build, {"wall.k_w": [200.0, 1000.0, 5000.0]},
                         metrics=mymodels.metrics, t_final=20.0, executor=client,
                         simulate_kwargs={"dt": 1e-3, "record": ["arm.x", "wall.f"]},
                         out="sweep.csv")
    table.rows[0]   # {"run": 0, "wall.k_w": 200.0, "status": "ok", "error": "", "runtime_s": ..., ...}
"""

from __future__ import annotations

import contextlib
import inspect
import itertools
import os
import pickle
import signal
import threading
import time as _time
import sys
import traceback
import types
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..errors import BlocksError, ParameterError, SolverConfigError, Terminated
from .table import SweepTable

__all__ = ["sweep", "SweepTable", "expand_grid", "sweep_diagram"]

_DIAGRAMS: "OrderedDict[Any, Any]" = OrderedDict()  # per process: (factory, kwargs) -> built diagram
_MAX_DIAGRAMS = 8


def expand_grid(grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Points of ``grid``: the cartesian product of a dict of lists (last key fastest), or a list of dicts.

    Raises
    ------
    ParameterError
        For an empty value list, points with different keys, or a grid of another type.
    """
    if isinstance(grid, Mapping):
        keys = list(grid)
        values = []
        for k in keys:
            v = grid[k]
            if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
                raise ParameterError(f"sweep grid: the values of '{k}' must be a list, got {type(v).__name__}",
                                     parameter=str(k))
            v = list(v)
            if not v:
                raise ParameterError(f"sweep grid: '{k}' has no values", parameter=str(k))
            values.append(v)
        return [dict(zip(keys, combo)) for combo in itertools.product(*values)]
    if isinstance(grid, Sequence) and not isinstance(grid, (str, bytes)):
        points = [dict(p) if isinstance(p, Mapping) else None for p in grid]
        if any(p is None for p in points):
            raise ParameterError("sweep grid: a list grid must hold dicts of parameter values")
        if points and any(set(p) != set(points[0]) for p in points):
            bad = next(p for p in points if set(p) != set(points[0]))
            raise ParameterError(f"sweep grid: every point must set the same names; {sorted(bad)} differs from "
                                 f"{sorted(points[0])}")
        return points
    raise ParameterError(f"sweep grid must be a dict of lists or a list of dicts, got {type(grid).__name__}")


def _split(point: Mapping[str, Any], links: Mapping[str, Sequence[str]]) -> tuple[dict, dict]:
    """Factory keyword arguments and parameter overrides of one grid point."""
    kwargs, params = {}, {}
    for name, value in point.items():
        if name in links:
            for path in links[name]:
                params[path] = value
        elif "." in name:
            params[name] = value
        else:
            kwargs[name] = value
    return kwargs, params


def sweep_diagram(factory: Callable[..., Any], kwargs: dict[str, Any]) -> Any:
    """The diagram ``factory(**kwargs)``, built once per process and reused by the sweep's runs.

    Parameters
    ----------
    factory : callable
        The sweep's diagram factory.
    kwargs : dict
        Its keyword arguments (the grid's names without a dot).

    Returns
    -------
    Diagram
        The same object for the same factory and arguments (the last few are kept).

    Raises
    ------
    ParameterError
        When the factory returns something other than a :class:`blocks.Diagram`.
    """
    key = (factory, repr(sorted(kwargs.items())))
    d = _DIAGRAMS.get(key)
    if d is None:
        d = factory(**kwargs)
        from ..diagram import Diagram
        if not isinstance(d, Diagram):
            raise ParameterError(f"the sweep factory returned {type(d).__name__}, not a blocks.Diagram",
                                 parameter="factory")
        _DIAGRAMS[key] = d
        while len(_DIAGRAMS) > _MAX_DIAGRAMS:
            _DIAGRAMS.popitem(last=False)
    else:
        _DIAGRAMS.move_to_end(key)
    return d


def _error_text(e: BaseException) -> str:
    text = f"{type(e).__name__}: {e}"
    if not isinstance(e, BlocksError):  # a bug in a factory or a metric: keep where it happened
        text += " | " + traceback.format_exc(limit=-2).strip().replace("\n", " / ")[-600:]
    return text


def _check_metrics(values: Any) -> dict[str, float]:
    if not isinstance(values, Mapping):
        raise TypeError(f"metrics must return a dict of floats, got {type(values).__name__}")
    out = {}
    for k, v in values.items():
        try:
            out[str(k)] = float(v)
        except (TypeError, ValueError):
            raise TypeError(f"metric '{k}' is {type(v).__name__}, not a float") from None
    return out


def _run_point(task: tuple) -> dict[str, Any]:
    """Run one grid point in this process; never raises (a failure is returned as an error row)."""
    factory, point, links, metrics, t_final, simulate_kwargs = task
    from ..simulator import simulate
    t0 = _time.perf_counter()
    try:
        kwargs, params = _split(point, links)
        d = sweep_diagram(factory, kwargs)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # divergence is reported as a row
            res = simulate(d, t_final, params=params, **simulate_kwargs)
        values = _check_metrics(metrics(res))
        return {"status": "ok", "error": "", "runtime_s": _time.perf_counter() - t0, "metrics": values}
    except Exception as e:  # one run's failure must not end the sweep
        return {"status": "error", "error": _error_text(e), "runtime_s": _time.perf_counter() - t0, "metrics": {}}


_BATCH_KEYS = {"solver", "dt", "record", "record_dt", "record_states", "inputs", "fused"}


def _simulate_keys() -> set[str]:
    from ..simulator import simulate
    return set(inspect.signature(simulate).parameters) - {"diagram", "t_final", "params", "progress"}


def sweep(factory: Callable[..., Any], grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]], *,
          metrics: Callable[[Any], Mapping[str, float]], t_final: float, executor: Any = None,
          workers: int | None = None, out: str | os.PathLike | None = None, progress: bool = True,
          simulate_kwargs: Mapping[str, Any] | None = None, links: Mapping[str, Sequence[str]] | None = None,
          batch_size: int | None = None) -> SweepTable:
    """Simulate once per grid point and tabulate metrics of each run.

    Parameters
    ----------
    factory : callable
        ``factory(**kwargs) -> Diagram``. Grid names without a dot are passed to it; names with a dot
        (``"wall.k_w"``) are parameter overrides of the built diagram, so a factory taking no arguments
        builds once per worker. For ``"processes"`` and Dask it must be picklable (a module-level function).
    grid : dict of lists or list of dicts
        The cartesian product of ``{"wall.k_w": [...], "ctrl.Kp": [...]}`` (last name fastest), or explicit
        points ``[{"wall.k_w": 100.0}, ...]``.
    metrics : callable
        ``metrics(result) -> {"name": float}`` for a :class:`blocks.Result`.
    t_final : float
        End time of every run [s].
    executor : None, "serial", "processes", "batch", a ``dask.distributed.Client`` or a ``concurrent.futures.Executor``
        Where the runs go. ``"batch"`` runs symbolic diagrams through one compiled kernel (:mod:`blocks.compiled.kernel`).
    workers : int, optional
        Processes for ``"processes"`` (default: the CPU count) or threads for ``"batch"``.
    out : path, optional
        Write the table there as CSV (atomically), also after an interruption (Ctrl-C, or SIGTERM from
        ``timeout``, SLURM, ``docker stop``: then :class:`~blocks.errors.Terminated` is raised) with the rows
        done so far.
    progress : bool
        Show a progress bar over runs (tqdm).
    simulate_kwargs : dict, optional
        Keywords of :func:`blocks.simulate` for every run (``solver``, ``dt``, ``record``, ``fused``...).
    links : dict of str to list of str, optional
        Grid names that set several parameters at once: ``{"gamma": ["est_D.Gamma", "est_C.Gamma"]}``.
    batch_size : int, optional
        Runs per kernel launch for ``"batch"`` (default: as many as fit in about 256 MB of samples;
        the next block computes while the metrics of one are taken, so two are alive at once).

    Returns
    -------
    SweepTable
        One row per grid point, in grid order.

    Raises
    ------
    ParameterError, SolverConfigError
        For a malformed grid, an unknown simulate keyword, an unknown executor, or a factory/metrics
        that cannot be sent to worker processes. Failures of single runs are rows, not exceptions.
    """
    points = expand_grid(grid)
    if not callable(factory):
        raise ParameterError(f"sweep factory must be callable, got {type(factory).__name__}", parameter="factory")
    if not callable(metrics):
        raise ParameterError(f"sweep metrics must be callable, got {type(metrics).__name__}", parameter="metrics")
    sim_kw = dict(simulate_kwargs or {})
    unknown = set(sim_kw) - _simulate_keys()
    if unknown:
        from ..errors import suggest
        name = sorted(unknown)[0]
        raise SolverConfigError(f"sweep: simulate_kwargs has unknown keyword '{name}'" + suggest(name, _simulate_keys())
                                + " (t_final and params are set by the sweep)", parameter=name)
    links = {k: [v] if isinstance(v, str) else list(v) for k, v in (links or {}).items()}
    t_final = float(t_final)
    names = list(points[0]) if points else []
    table = SweepTable([str(n) for n in names], [], [])
    results: dict[int, dict[str, Any]] = {}
    tasks = [(factory, p, links, metrics, t_final, sim_kw) for p in points]
    kind = _executor_kind(executor)
    if kind in ("processes", "dask", "executor"):
        _check_picklable(factory, metrics, kind)
    bar = _bar(progress, len(points))
    with _terminate_as_interrupt() as term:
        try:
            _run_all(kind, executor, tasks, results, workers, batch_size, bar)
        except KeyboardInterrupt:
            if term:  # a run turned the interrupt into SimulationInterrupted: say it was SIGTERM
                raise Terminated("sweep terminated (SIGTERM); the rows done so far were kept") from None
            raise
        finally:
            if bar is not None:
                bar.close()
            _fill(table, points, results)
            if out is not None:
                table.to_csv(out)
    return table


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM stops the sweep as Ctrl-C does (the rows so far are kept, and written to ``out``).

    ``timeout``, SLURM, ``docker stop`` and Kubernetes send SIGTERM, whose default action ends the process
    at once. Only in the main thread (where Python handles signals) and only over the default action
    (a handler of the caller's stays); a second SIGTERM while the rows are written is ignored. Yields a
    list that holds the signal once one came.
    """
    came: list[int] = []
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL:
        yield came
        return

    def handler(signum: int, frame: Any) -> None:
        came.append(signum)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated("sweep terminated (SIGTERM); the rows done so far were kept")
    signal.signal(signal.SIGTERM, handler)
    try:
        yield came
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run_all(kind, executor, tasks, results, workers, batch_size, bar) -> None:
    if kind == "serial":
        for i, task in enumerate(tasks):
            results[i] = _run_point(task)
            _tick(bar)
    elif kind == "batch":
        _run_batch(tasks, results, workers, batch_size, bar)
    else:
        _run_futures(kind, executor, tasks, results, workers, bar)


def _executor_kind(executor: Any) -> str:
    if executor is None or executor == "serial":
        return "serial"
    if isinstance(executor, str):
        if executor in ("processes", "batch"):
            return executor
        raise ParameterError(f"unknown sweep executor '{executor}' (choose None, 'serial', 'processes', 'batch', a "
                             f"dask.distributed.Client or a concurrent.futures.Executor)", parameter="executor")
    if type(executor).__module__.startswith("distributed") and hasattr(executor, "map"):
        return "dask"
    from concurrent.futures import Executor
    if isinstance(executor, Executor):
        return "executor"
    raise ParameterError(f"sweep executor of type {type(executor).__name__} is not supported", parameter="executor")


def _check_picklable(factory, metrics, kind) -> None:
    for what, obj in (("factory", factory), ("metrics", metrics)):
        try:
            pickle.dumps(obj)
        except Exception as e:
            raise ParameterError(f"sweep {what} {obj!r} cannot be sent to worker processes ({kind}): {e}; define "
                                 f"it as a module-level function (not a lambda or a local function)",
                                 parameter=what) from None


def _bar(progress: bool, total: int):
    if not progress:
        return None
    from tqdm.auto import tqdm
    return tqdm(total=total, unit="run", desc="sweep")


def _tick(bar, n: int = 1) -> None:
    if bar is not None:
        bar.update(n)


def _run_futures(kind, executor, tasks, results, workers, bar) -> None:
    if kind == "dask":
        from distributed import as_completed
        futures = executor.map(_run_point, tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                results[i] = fut.result()
            except Exception as e:  # the worker itself died (the run's own errors come back as rows)
                results[i] = {"status": "error", "error": f"worker failed: {type(e).__name__}: {e}",
                              "runtime_s": float("nan"), "metrics": {}}
            _tick(bar)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed as cf_completed
    own = kind == "processes"
    if own:
        import multiprocessing as mp
        method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, mp_context=mp.get_context(method))
    else:
        pool = executor
    try:
        futs = {pool.submit(_run_point, t): i for i, t in enumerate(tasks)}
        for fut in cf_completed(futs):
            i = futs[fut]
            try:
                results[i] = fut.result()
            except Exception as e:  # BrokenProcessPool: a worker crashed hard
                results[i] = {"status": "error", "error": f"worker failed: {type(e).__name__}: {e}",
                              "runtime_s": float("nan"), "metrics": {}}
            _tick(bar)
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def _run_batch(tasks, results, workers, batch_size, bar) -> None:
    from ..compiled.kernel_runs import batch_simulate
    if not tasks:
        return
    factory, _, links, metrics, t_final, sim_kw = tasks[0]
    bad = set(sim_kw) - _BATCH_KEYS
    if bad:
        raise SolverConfigError(f"the batch executor does not take simulate keyword '{sorted(bad)[0]}' (it takes "
                                f"{sorted(_BATCH_KEYS)})", parameter=sorted(bad)[0])
    kw = {k: v for k, v in sim_kw.items() if k != "fused"}
    groups: "OrderedDict[str, list[tuple[int, dict, dict]]]" = OrderedDict()
    for i, (_, point, *_rest) in enumerate(tasks):
        try:
            kwargs, params = _split(point, links)
        except Exception as e:
            results[i] = {"status": "error", "error": _error_text(e), "runtime_s": 0.0, "metrics": {}}
            continue
        groups.setdefault(repr(sorted(kwargs.items())), []).append((i, kwargs, params))
    for members in groups.values():
        try:
            d = sweep_diagram(factory, members[0][1])
        except Exception as e:
            for i, _, _ in members:
                results[i] = {"status": "error", "error": _error_text(e), "runtime_s": 0.0, "metrics": {}}
                _tick(bar)
            continue
        # two blocks of runs are alive at once (see below): half the memory budget each
        size = batch_size or max(1, _default_batch_size(d, t_final, kw) // 2)
        parts = [members[a:a + size] for a in range(0, len(members), size)]

        def launch(part: list, d: Any = d) -> tuple[float, list]:
            t0 = _time.perf_counter()
            outs = batch_simulate(d, [p for _, _, p in part], t_final, threads=workers,
                                  progress=bar if bar is not None else False, **kw)
            return (_time.perf_counter() - t0) / len(part), outs

        # the next block's kernel runs while this block's metrics are taken (Python, one core: the
        # kernel's threads use the other one meanwhile, which would otherwise wait)
        ahead = ThreadPoolExecutor(1)
        try:
            pending = ahead.submit(launch, parts[0])
            for j, part in enumerate(parts):
                share, outs = pending.result()
                if j + 1 < len(parts):
                    pending = ahead.submit(launch, parts[j + 1])
                _record_batch(part, outs, share, metrics, results, bar)
        finally:  # after Ctrl-C (or an error) the rows so far are returned without waiting for a block ahead
            ahead.shutdown(wait=False, cancel_futures=True)


def _record_batch(part: list, outs: list, share: float, metrics: Any, results: dict, bar: Any) -> None:
    """The rows of one block of batch runs: status, time share and metrics of each."""
    for (i, _, _), res in zip(part, outs):
        if isinstance(res, BaseException):
            results[i] = {"status": "error", "error": _error_text(res), "runtime_s": share, "metrics": {}}
            continue
        try:
            results[i] = {"status": "ok", "error": "", "runtime_s": share, "metrics": _check_metrics(metrics(res))}
        except Exception as e:
            results[i] = {"status": "error", "error": _error_text(e), "runtime_s": share, "metrics": {}}
    # the kernel advanced the bar for the runs it ran; runs refused before it (bad parameters) here
    _tick(bar, sum(1 for o in outs if isinstance(o, BlocksError) and getattr(o, "result", None) is None))


def _default_batch_size(d, t_final: float, kw: dict) -> int:
    from ..sim.recorder import resolve_signals
    n_rows = sum(int(np.prod(d.flat.leaves[leaf].output_ports[port].shape) or 1)
                 for leaf, port in resolve_signals(d, kw.get("record")).values()) + 8
    n_cols = t_final / (kw.get("dt") or 1e-3) + 2
    return max(1, int(512e6 / (8.0 * n_rows * n_cols)))


def _fill(table: SweepTable, points: list[dict], results: dict[int, dict]) -> None:
    metric_names: list[str] = []
    for i in sorted(results):
        for k in results[i]["metrics"]:
            if k not in metric_names:
                metric_names.append(k)
    table.metric_names = metric_names
    table.rows = []
    for i in sorted(results):
        r = results[i]
        row = {"run": i, **{str(k): _plain(v) for k, v in points[i].items()},
               "status": r["status"], "error": r["error"], "runtime_s": float(r["runtime_s"]), **r["metrics"]}
        table.rows.append(row)


def _plain(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v
