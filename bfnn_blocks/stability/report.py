r"""Section III of the paper checked by the machine: model properties, the BLF, and the Lyapunov argument.

Entry point :func:`run_stability_checks` returns a :class:`StabilityReport`
(printable with :meth:`StabilityReport.format`, saved with
:meth:`StabilityReport.write_json`). It runs

1. the model properties of :mod:`bfnn_blocks.stability.model` (D, D_x positive
   definite; ``Ddot - 2C`` and ``Dx_dot - 2C_x`` skew-symmetric with eq. (3)
   corrected, and eq. (3) as printed failing; ``G_x = J^-T G`` by virtual work);
2. the BLF checks of :mod:`bfnn_blocks.stability.blf` ((18)-(21));
3. per gain set and mode (``model="true"`` / ``"bfnn"``), the Lyapunov
   function V1 (24) of :mod:`bfnn_blocks.stability.lyapunov` differentiated by
   CasADi along the closed loop and compared with (25)/(27) term by term, and
   the ultimate bound (28) with the paper's and the corrected gamma, nu
   (:mod:`bfnn_blocks.stability.derivative`), at random states around the
   trajectory (:mod:`bfnn_blocks.stability.samples`) and along a simulated
   trajectory (:mod:`bfnn_blocks.stability.trajectory`, including (30), (31)).

Every claim is a :class:`~bfnn_blocks.stability.result.CheckResult` whose
``kind`` says whether a failure is an error of ours (``property``) or a
finding about the paper (``paper``, ``corrected``, ``assumption``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from blocks.context import layout_of
from blocks.files import atomic_write
from blocks.errors import ParameterError, suggest

from ..diagram import PAPER_DEFAULTS, paper_diagram
from .blf import blf_checks
from .derivative import Constants, bound_checks, check_identities, constants, evaluate_points
from .lyapunov import build_lyapunov
from .model import model_checks
from .result import CheckResult
from .samples import FAMILIES, sample_states
from .trajectory import simulate_for_checks, trajectory_checks

__all__ = ["GAIN_SETS", "CaseReport", "StabilityReport", "lyapunov_case", "run_stability_checks"]

GAIN_SETS: dict[str, dict[str, tuple[float, float]]] = {
    "paper": {"K1": (40.0, 60.0), "Kp": (80.0, 80.0), "Kr": (20.0, 20.0)},
    "high_gain": {"K1": (40.0, 60.0), "Kp": (1000.0, 1000.0), "Kr": (20.0, 20.0)},
}
"""The gain sets of the default report: Section IV's, and the same with Kp = diag(1000, 1000)."""


@dataclass
class CaseReport:
    """The Lyapunov checks of one gain set and mode."""

    name: str
    mode: str
    sign: str
    gains: dict[str, Any]
    checks: list[tuple[str, CheckResult]]
    constants: Constants
    info: dict[str, Any]
    runtime_s: float

    def to_dict(self) -> dict[str, Any]:
        info = {k: v for k, v in self.info.items() if k != "arrays"}
        return {"name": self.name, "model": self.mode, "sign": self.sign,
                "gains": {k: list(v) for k, v in self.gains.items()}, "constants": self.constants.to_dict(),
                "info": json.loads(json.dumps(info, default=_default)), "runtime_s": self.runtime_s,
                "checks": [{"section": s, **c.to_dict()} for s, c in self.checks]}


def _default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


@dataclass
class StabilityReport:
    """All checks: model properties, BLF, and one :class:`CaseReport` per gain set and mode."""

    model: list[CheckResult]
    blf: list[CheckResult]
    cases: list[CaseReport]
    config: dict[str, Any] = field(default_factory=dict)

    def all_checks(self) -> list[tuple[str, CheckResult]]:
        out = [("model", c) for c in self.model] + [("blf", c) for c in self.blf]
        for case in self.cases:
            out += [(f"{case.name}/{case.mode}/{s}", c) for s, c in case.checks]
        return out

    def errors(self) -> list[tuple[str, CheckResult]]:
        """Failed ``property`` checks: the model or the implementation is wrong."""
        return [(s, c) for s, c in self.all_checks() if c.is_error]

    def paper_failures(self) -> list[tuple[str, CheckResult]]:
        return [(s, c) for s, c in self.all_checks() if c.kind != "property" and not c.holds]

    @property
    def exit_code(self) -> int:
        """0 if every ``property`` holds, 1 otherwise (a failed claim of the paper is not an error)."""
        return 1 if self.errors() else 0

    def to_dict(self) -> dict[str, Any]:
        return {"config": self.config, "exit_code": self.exit_code,
                "summary": {"checks": len(self.all_checks()), "property_failures": len(self.errors()),
                            "paper_claims_failing": sorted({c.name for _, c in self.paper_failures()})},
                "model": [c.to_dict() for c in self.model], "blf": [c.to_dict() for c in self.blf],
                "cases": [c.to_dict() for c in self.cases]}

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON to ``path``, atomically (:func:`blocks.files.atomic_write`).

        Parameters
        ----------
        path : str or Path
            The ``.json`` file (its folder is created).
        """
        text = json.dumps(self.to_dict(), indent=1, default=_default)
        return atomic_write(path, lambda fh: fh.write(text.encode()))

    def markdown_summary(self, figures: Mapping[tuple[str, str], Any] | None = None) -> str:
        """``stability_summary.md``: verdict, each claim in plain words, what failed and why, figures, legend.

        Parameters
        ----------
        figures : mapping, optional
            ``(gain set, model) -> path`` of the figures of :meth:`write_figures`, shown with their case.
        """
        from .summary import markdown_summary
        return markdown_summary(self, figures)

    def write_figures(self, out: str | Path) -> dict[tuple[str, str], Path]:
        """Write one figure per case into folder ``out`` (V1 and the bounds (30)); returns their paths.

        Parameters
        ----------
        out : str or Path
            Output folder.
        """
        from .summary import write_figures
        return write_figures(self, out)

    def format(self, *, claims: bool = True) -> str:
        """A readable report: one line per claim (HOLDS / FAILS, kind, worst margin, where), then a legend."""
        lines: list[str] = []
        legend: dict[str, str] = {}

        def emit(c: CheckResult) -> None:
            legend.setdefault(c.name, c.claim)
            verdict = "HOLDS" if c.holds else "FAILS"
            lines.append(f"  {verdict} {c.kind:10s} {c.name:36s} {_margin_text(c):28s} {_where_text(c.where)}")
            if not c.holds and c.details.get("note"):
                lines.append(f"        note: {c.details['note']}")

        lines.append("== Model properties (bfnn_blocks.arm_model, Table I) ==")
        for c in self.model:
            emit(c)
        lines.append("== Barrier Lyapunov function (18)-(21) ==")
        for c in self.blf:
            emit(c)
        for case in self.cases:
            g = ", ".join(f"{k} = diag({v[0]:g}, {v[1]:g})" for k, v in case.gains.items())
            k = case.constants
            lines.append(f"== Lyapunov argument: gains '{case.name}' ({g}), model = {case.mode}, sign = {case.sign} ==")
            lines.append(f"  run: {case.info.get('status')}, {case.info.get('samples')} samples to "
                         f"{case.info.get('t_final', 0):.3g} s (RK4); lambda_max(D_x) on the trajectory = "
                         f"{k.lam_max_Dx:.4g} kg")
            lines.append(f"  paper:     gamma = min(2 k1i, 2 lmin(Kp)/lmax(D_x)) = {k.gamma_paper:.4g}, "
                         f"nu = 1/2 sum |W*|^2 = {k.nu_paper:.4g}")
            lines.append("  corrected: gamma = min(k1i, 2 lmin(Kp)/lmax(D_x)"
                         + (", delta_j Gamma_j" if case.mode == "bfnn" else "") + f") = {k.gamma:.4g}, "
                         + (f"nu = sum delta_j/2 |W*_j|^2 = {k.nu:.4g}" if case.mode == "bfnn" else "nu = 0"))
            vr = case.info.get("Vdot_over_V")
            if vr:
                lines.append(f"  along the trajectory (dV1/dt)/V1 lies in [{vr['min']:.4g}, {vr['max']:.4g}] 1/s")
            if case.mode == "bfnn":
                j = case.info.get("V1_jumps", {})
                lines.append(f"  W* := least-squares fit of the true D_x, C_x, G_x onto the network regressors along "
                             f"the trajectory; V1 jumps at {j.get('count', 0)} node insertions "
                             f"(largest +{max(j.get('max', 0.0), 0.0):.3g})")
            section = None
            for s, c in case.checks:
                if s != section:
                    lines.append(f"  -- {s}")
                    section = s
                emit(c)
        errs = self.errors()
        lines.append("== Summary ==")
        lines.append(f"  {len(self.all_checks())} checks; {len(errs)} failed properties (errors of the model or of "
                     f"this library){': ' + ', '.join(sorted({c.name for _, c in errs})) if errs else ''}")
        pf = sorted({c.name for _, c in self.paper_failures()})
        lines.append(f"  claims of the paper (or hypotheses of its proof) failing somewhere: {', '.join(pf) or 'none'}")
        if claims:
            lines.append("== Claims ==")
            for name, claim in legend.items():
                lines.append(f"  {name}: {claim}")
        return "\n".join(lines)


def _margin_text(c: CheckResult) -> str:
    d = c.details
    for key in ("max_relative_error", "max_relative_symmetric_part", "max_relative_residual"):
        if isinstance(d.get(key), float):
            return f"max rel. error {d[key]:.2g}"
    if "worst_relative_margin" in d:
        return f"margin {c.margin:.3g} (rel {d['worst_relative_margin']:.2g})"
    return f"margin {c.margin:.4g}"


def _where_text(w: Mapping[str, Any]) -> str:
    parts = []
    for k in ("t", "q", "qdot", "z1", "z2", "z", "mu", "identity", "index"):
        if k in w and w[k] is not None:
            v = w[k]
            if isinstance(v, float):
                v = f"{v:.4g}"
            elif isinstance(v, list):
                v = "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
            parts.append(f"{k}={v}")
            if k == "index" and "t" in w:
                parts.pop()
    return " ".join(parts[:4])[:80]


def _gains_overrides(gains: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in gains.items():
        if k not in ("K1", "Kp", "Kr"):
            raise ParameterError(f"unknown gain '{k}'" + suggest(k, ("K1", "Kp", "Kr")), parameter=k)
        a = np.asarray(v, dtype=float).ravel()
        if a.shape != (2,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ParameterError(f"gain '{k}' must be two positive numbers (a diagonal), got {list(np.ravel(v))}",
                                 parameter=k)
        out[k] = tuple(a)
    return out


def lyapunov_case(name: str, gains: Mapping[str, Any], *, model: str = "bfnn", sign: str = "sgn",
                  t_final: float = 3.0, dt: float = 1e-3, n_points: int = 200, seed: int = 0,
                  overrides: Mapping[str, Any] | None = None) -> CaseReport:
    """The Lyapunov checks for one gain set and mode.

    Parameters
    ----------
    name : str
        Label of the gain set.
    gains : mapping
        ``K1``, ``Kp``, ``Kr`` as diagonals (2,) (missing ones: the paper's).
    model : {"bfnn", "true"}
    sign : {"sgn", "tanh"}
    t_final : float
        Simulated time [s].
    dt : float
        RK4 step [s].
    n_points : int
        Random states per family.
    seed : int
    overrides : mapping, optional
        Further :func:`paper_diagram` overrides.
    """
    t0 = time.perf_counter()
    g = _gains_overrides(gains)
    full = {**{k: GAIN_SETS["paper"][k] for k in ("K1", "Kp", "Kr")}, **g}
    d = paper_diagram(model=model, sign=sign, **full, **dict(overrides or {}))
    L = build_lyapunov(d)
    r, status = simulate_for_checks(d, t_final, dt=dt)
    checks, const, info = trajectory_checks(L, r, status=status)
    sec = "trajectory"
    out: list[tuple[str, CheckResult]] = [(sec, c) for c in checks]
    arm = layout_of(d).x_slots["arm"]
    q_traj = np.asarray(r.x)[:, arm.start:arm.start + 2]
    for i, fam in enumerate(FAMILIES):
        if fam == "weights_only" and model != "bfnn":
            continue
        pts = sample_states(L, q_traj, n_points, family=fam, seed=seed + i)
        ev = evaluate_points(L, pts)
        lbl = f"{n_points} random states '{fam}' around the trajectory"
        if fam == "generic":
            out += [(f"states:{fam}", c) for c in check_identities(L, ev, label=lbl)]
        c_pts = constants(L, ev, lam_max_Dx=max(const.lam_max_Dx, float(np.max(ev["lam_max_Dx"]))))
        out += [(f"states:{fam}", c) for c in bound_checks(L, ev, c_pts, label=lbl)]
    return CaseReport(name, model, sign, full, out, const, info, time.perf_counter() - t0)


def run_stability_checks(*, gain_sets: Mapping[str, Mapping[str, Any]] | None = None,
                         models: Sequence[str] = ("true", "bfnn"), sign: str = "sgn", t_final: float = 3.0,
                         dt: float = 1e-3, n_points: int = 200, seed: int = 0,
                         overrides: Mapping[str, Any] | None = None,
                         progress: Callable[[str], None] | None = None) -> StabilityReport:
    """Run every check (see the module docstring).

    Parameters
    ----------
    gain_sets : mapping of str to mapping, optional
        Name -> ``{"K1": (a, b), "Kp": (a, b), "Kr": (a, b)}``; default :data:`GAIN_SETS`.
    models : sequence of {"true", "bfnn"}
    sign : {"sgn", "tanh"}
        The switching term of (21).
    t_final : float
        Simulated time per case [s] (default 3).
    dt : float
        Fixed RK4 step [s].
    n_points : int
        Random states per family and case.
    seed : int
    overrides : mapping, optional
        Further :func:`paper_diagram` overrides (e.g. ``{"k_w": 5000}``).
    progress : callable, optional
        Called with a short message before each stage.

    Returns
    -------
    StabilityReport
    """
    for m in models:
        if m not in ("true", "bfnn"):
            raise ParameterError(f"model must be 'true' or 'bfnn', got {m!r}", parameter="model")
    if sign not in ("sgn", "tanh"):
        raise ParameterError(f"sign must be 'sgn' or 'tanh', got {sign!r}", parameter="sign")
    for k in (overrides or {}):
        if k in ("model", "sign", "K1", "Kp", "Kr") or k not in PAPER_DEFAULTS:
            raise ParameterError(f"override '{k}' is not allowed here (use the gain sets, models and sign "
                                 f"arguments, or a paper_diagram parameter)" + suggest(k, PAPER_DEFAULTS),
                                 parameter=k)
    sets = dict(GAIN_SETS if gain_sets is None else gain_sets)
    say = progress or (lambda s: None)
    say("model properties")
    mc = model_checks()
    say("barrier Lyapunov function")
    bc = blf_checks()
    cases = []
    for name, gains in sets.items():
        for m in models:
            say(f"Lyapunov argument: gains '{name}', model = {m}")
            cases.append(lyapunov_case(name, gains, model=m, sign=sign, t_final=t_final, dt=dt,
                                       n_points=n_points, seed=seed, overrides=overrides))
    config = {"gain_sets": {k: {g: list(v) for g, v in s.items()} for k, s in sets.items()},
              "models": list(models), "sign": sign, "t_final_s": t_final, "dt_s": dt, "solver": "rk4",
              "n_points": n_points, "seed": seed, "overrides": dict(overrides or {})}
    return StabilityReport(mc, bc, cases, config)
