r"""``stability_summary.md``: the checks of :mod:`bfnn_blocks.stability.report` as a report a control engineer reads.

It opens with one verdict line (is anything wrong with the model or this implementation? which
statements of the paper fail?), says what each claim is in plain words with its equation number,
shows per gain set and controller mode what held and what failed and why, points to the figures of
V1 along the simulated runs (:func:`write_figures`), and ends with a legend of the identifiers used in
``stability.json``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from blocks.files import atomic_write

from .result import CheckResult

__all__ = ["markdown_summary", "write_figures", "TITLES", "WHY"]

TITLES: dict[str, tuple[str, str]] = {
    "inertia_positive_definite": ("(2)", "the inertia matrices D(q) and D_x(q) = J^-T D J^-1 are symmetric positive "
                                  "definite (away from the stretched arm, |sin q2| >= 0.1)"),
    "skew_joint": ("(1)", "Ddot - 2C is skew-symmetric in joint space"),
    "skew_cartesian": ("(3), corrected", "Ddot_x - 2C_x is skew-symmetric with C_x = J^-T (C - D J^-1 Jdot) J^-1"),
    "skew_cartesian_eq3_as_printed": ("(3), as printed", "Ddot_x - 2C_x is skew-symmetric with C_x as printed"),
    "cartesian_equivalence": ("(1)-(4), (3) corrected", "the Cartesian model D_x xddot + C_x xdot + G_x = J^-T tau "
                              "is the joint model written in Cartesian coordinates"),
    "cartesian_equivalence_eq3_as_printed": ("(1)-(4), (3) as printed", "the Cartesian model with C_x as printed "
                                             "is the joint model written in Cartesian coordinates"),
    "gravity_virtual_work": ("(4)", "G_x = J^-T G is the gravity force of the potential energy (virtual work)"),
    "blf_quadratic_limit": ("(19)", "the barrier function tends to the quadratic z^2/2 as mu -> infinity"),
    "blf_rho_phi": ("(18), (20), (21)", "rho_i phi_i equals the barrier value V_i, and rho = dV/dz"),
    "blf_barrier": ("(18)", "the barrier function increases with |z| and is unbounded as |z| -> mu"),
    "blf_part": ("(24)", "derivative of the barrier part of V1, term by term"),
    "skew_term": ("(23)", "the term 1/2 z2^T (Ddot_x - 2C_x) z2 vanishes along the closed loop"),
    "z2_part": ("(23)", "derivative of 1/2 z2^T D_x z2, term by term (sign of E_x as defined by (22))"),
    "weight_part": ("(24)", "derivative of the weight-error part sum_j |W~_j|^2 / (2 Gamma_j)"),
    "adaptive_law": ("(26)", "with the adaptive law (26), the weight terms cancel the network-error coupling"),
    "eq25": ("(25), corrected", "dV1/dt term by term, with the sign of E_x corrected"),
    "eq25_as_printed": ("(25), as printed", "dV1/dt term by term as printed"),
    "eq27_complete": ("(27), completed", "dV1/dt = -sum k1i V_i - z2^T Kp z2 - sum delta W~.W - z2^T (Kr s(z2) + E_x)"),
    "eq27_as_printed": ("(27), as printed", "dV1/dt = -sum k1i V_i - z2^T Kp z2 - sum delta W~.W, as an equality"),
    "bound_28_paper": ("(28), as printed", "dV1/dt <= -gamma V1 + nu with the paper's gamma and nu"),
    "bound_28_corrected": ("(28), corrected", "dV1/dt <= -gamma V1 + nu with the corrected gamma and nu, at the "
                           "states where the hypothesis Kr_ii >= |E_x,i| holds"),
    "bound_28_explicit": ("(28), corrected, no hypothesis", "dV1/dt <= -gamma V1 + nu + max(0, -z2^T (Kr s(z2) + "
                          "E_x)): the corrected bound with the robust term kept, at every state"),
    "assumption_Kr_bounds_Ex": ("(23), hypothesis", "the robust gain dominates the network error: Kr_ii >= |E_x,i|"),
    "V1_continuous": ("(30), hypothesis", "V1 is continuous in time, so (28) integrates to (30)"),
    "bound_30_paper": ("(30), as printed", "V1(t) <= exp(-gamma t) V1(0) + nu/gamma (1 - exp(-gamma t)), paper's "
                       "gamma and nu"),
    "bound_30_corrected": ("(30), corrected", "V1(t) <= exp(-gamma t) V1(0) + nu/gamma (1 - exp(-gamma t)), "
                           "corrected gamma and nu"),
    "z1_below_V1": ("(31), first step", "1/2 |z1|^2 <= V1"),
    "bound_31_corrected": ("(31), corrected", "|z1| <= sqrt(2 (V1(0) + nu/gamma)) (printed without the square root)"),
    "bound_31_barrier": ("(31), barrier form", "|z1_i| <= mu_i sqrt((2/pi) arctan(pi B/mu_i^2)) < mu_i with B = "
                         "V1(0) + nu/gamma: the error never reaches the barrier"),
}
"""Check name -> (equation, the claim in plain words)."""

WHY: dict[str, str] = {
    "skew_cartesian_eq3_as_printed": "eq. (3) as printed has J where Jdot belongs (J^-T D J^-1 J J^-1, which "
                                     "reduces to J^-T D J^-1); with C_x = J^-T (C - D J^-1 Jdot) J^-1 it holds.",
    "cartesian_equivalence_eq3_as_printed": "the same misprint of eq. (3): as printed, the Cartesian model is not "
                                            "the joint model.",
    "eq25_as_printed": "the sign of E_x is flipped in (23) and (25) (E_x is defined by (22) as the true model minus "
                       "the network). Harmless for the proof, which only uses |E_x|; with the exact model E_x = 0.",
    "eq27_as_printed": "(27) drops the term -z2^T (Kr s(z2) + E_x). That term is <= 0 only while Kr_ii >= |E_x,i|, "
                       "so (27) is an inequality under that hypothesis, not an equality.",
    "bound_28_paper": "the paper's gamma is too large: the barrier part decays at k1i, not 2 k1i (rho phi equals the "
                      "barrier value itself), and the weight errors decay at delta_j Gamma_j at best, a rate missing "
                      "from the paper's gamma; its nu omits delta.",
    "bound_30_paper": "it integrates (28) with the paper's gamma and nu.",
    "bound_30_corrected": "it needs (28) with the corrected constants at every instant and a continuous V1.",
    "assumption_Kr_bounds_Ex": "with W* fitted along the run, the network error E_x exceeds the robust gain Kr at "
                               "times; nothing in the controller guarantees this hypothesis of the proof.",
    "V1_continuous": "a new node gets the weight that keeps the network output continuous, while its ideal weight W* "
                     "is fixed, so |W~|^2, and V1, jump at each node insertion; (30) does not allow for jumps.",
}
"""Check name -> why the claim fails where it fails (the measured figures are added)."""

KIND = {"property": "must hold", "paper": "the paper, as printed", "corrected": "corrected form",
        "assumption": "hypothesis of the proof"}
SECTIONS = {"trajectory": "along the run", "states:generic": "random states",
            "states:z2_zero": "random states, z2 = 0", "states:weights_only": "random states, weights only"}
SECTION_LEGEND = {
    "along the run": "the closed loop simulated for the case (RK4), every sample",
    "random states": "random closed-loop states around the joint angles of the run (|z1_i| < mu_i)",
    "random states, z2 = 0": "random states with zero velocity error z2: V1 reduces to the barrier part, which "
                             "shows its decay rate k1i",
    "random states, weights only": "x = x_r and z2 = 0, weights W = f W* with f in [-1, 4] (f = 0: an untrained "
                                   "network): only the weight errors are left, which shows their rate delta_j Gamma_j",
}


def _title(name: str) -> tuple[str, str]:
    return TITLES.get(name, ("", name.replace("_", " ")))


def _pct(x: float) -> str:
    if x == 0:
        return "0"
    return f"{abs(x) * 100:.2g} %" if abs(x) >= 1e-4 else f"{abs(x):.1e}"


def _esc(text: str) -> str:
    """A table cell: a ``|`` of the text is not a column separator."""
    return text.replace("|", "\\|")


def _amount(c: CheckResult) -> str:
    """How much a claim holds or fails by, in words."""
    d = c.details
    for key in ("max_relative_error", "max_relative_symmetric_part", "max_relative_residual"):
        if isinstance(d.get(key), float):
            return f"relative error {d[key]:.2g}"
    if "worst_relative_margin" in d:
        r = float(d["worst_relative_margin"])
        return f"margin {_pct(r)}" if c.holds else f"violated by {_pct(r)}"
    if c.name == "V1_continuous":
        return (f"V1 jumps at {d.get('node_insertions_changing_z', 0)} node insertions, by up to "
                f"+{max(-c.margin, 0.0):.3g}")
    if c.name == "assumption_Kr_bounds_Ex":
        return (f"margin {c.margin:.3g} N" if c.holds else f"|E_x| exceeds Kr by {-c.margin:.3g} N"
                f" ({_pct(d.get('fraction_violated', 0.0))} of the points)")
    return f"margin {c.margin:.3g}"


def _where(c: CheckResult) -> str:
    t = c.where.get("t")
    return f" at t = {t:.3g} s" if isinstance(t, float) and not c.holds else ""


def _cell(c: CheckResult | None) -> str:
    if c is None:
        return "-"
    return ("holds" if c.holds else "**fails**") + f", {_amount(c)}{_where(c)}"


def _case_title(case: Any) -> str:
    g = ", ".join(f"{k} = diag({v[0]:g}, {v[1]:g})" for k, v in case.gains.items())
    who = {"paper": "the paper's gains", "high_gain": "high feedback gain"}.get(case.name, f"gains '{case.name}'")
    mode = ("the BFNN estimates (the learning controller)" if case.mode == "bfnn"
            else "the exact model (D_x, C_x, G_x known)")
    return f"{who[0].upper()}{who[1:]} ({g}), controller with {mode}, {case.sign}(z2) in (21)"


def _figure_name(case: Any) -> str:
    """File name of the figure of ``case`` (see :func:`write_figures`)."""
    return f"stability_{case.name}_{case.mode}.png"


def write_figures(report: Any, out: str | Path) -> dict[tuple[str, str], Path]:
    """One figure per case: V1 along the run with the bounds (30), and dV1/dt against the bound (28).

    Parameters
    ----------
    report : StabilityReport
        A report computed in this process (the trajectories are not in ``stability.json``).
    out : str or Path
        Output folder.

    Returns
    -------
    dict
        ``(gain set, model) -> path`` of each figure written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = {}
    for case in report.cases:
        arrays = case.info.get("arrays")
        if not arrays:
            continue
        t, V, Vd = (np.asarray(arrays[k], dtype=float) for k in ("t", "V", "Vdot"))
        k = case.constants
        fig, (a, b) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
        a.semilogy(t, V, color="tab:blue", lw=1.4, label="V1 along the run")
        for gamma, nu, style, lab in ((k.gamma_paper, k.nu_paper, "--", "paper"), (k.gamma, k.nu, "-", "corrected")):
            bound = np.exp(-gamma * t) * V[0] + nu / gamma * (1 - np.exp(-gamma * t))
            a.semilogy(t, bound, "k" + style, lw=1, label=f"(30), {lab}: gamma = {gamma:.3g}, nu = {nu:.3g}")
        positive = V[V > 0]
        if positive.size:  # a bound decaying to 1e-100 would hide V1 itself
            a.set_ylim(bottom=max(a.get_ylim()[0], float(positive.min()) / 1e3))
        a.set_ylabel("V1"), a.legend(fontsize="small"), a.grid(True, which="both", alpha=0.3)
        a.set_title(f"{case.name}, model = {case.mode}: V1 (24) and the bound (30)", fontsize="medium")
        b.plot(t, Vd, color="tab:blue", lw=1.2, label="dV1/dt along the run")
        for gamma, nu, style, lab in ((k.gamma_paper, k.nu_paper, "--", "paper"), (k.gamma, k.nu, "-", "corrected")):
            b.plot(t, -gamma * V + nu, "k" + style, lw=1, label=f"-gamma V1 + nu (28), {lab}")
        b.set_yscale("symlog", linthresh=max(1e-3, float(np.percentile(np.abs(Vd), 10))))
        b.set_xlabel("t [s]"), b.set_ylabel("dV1/dt [1/s]"), b.legend(fontsize="small"), b.grid(True, alpha=0.3)
        b.set_title("(28) holds where dV1/dt is below the bound", fontsize="medium")
        fig.tight_layout()
        path = Path(out) / _figure_name(case)
        atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
        plt.close(fig)
        written[(case.name, case.mode)] = path
    return written


def _verdict(report: Any) -> str:
    checks = report.all_checks()
    must = [c for _, c in checks if c.kind == "property"]
    errors = report.errors()
    paper = sorted({c.name for _, c in checks if c.kind == "paper" and not c.holds})
    other = sorted({c.name for _, c in checks if c.kind in ("corrected", "assumption") and not c.holds})
    if errors:
        names = ", ".join(sorted({_title(c.name)[1] for _, c in errors}))
        return (f"**Verdict: ERROR. {len(errors)} of the {len(must)} checks that must hold for a correct model and "
                f"implementation fail ({names}): the arm model or this library is wrong; the findings about the "
                f"paper below cannot be trusted until this is fixed.**")
    eqs = _labels(paper, short=True)
    return (f"**Verdict: no error in the model or in this implementation: all {len(must)} checks that must hold, "
            f"hold. The proof of the paper does not hold as printed: {len(paper)} of its statements fail "
            f"(equations {eqs or 'none'}), and {len(other)} corrected statements or hypotheses of the proof fail "
            f"on these runs ({_labels(other, short=False) or 'none'}); the reasons are given below.**")


def _labels(names: list[str], short: bool) -> str:
    """One label per check, in equation order: the equation alone if ``short`` and that names each one."""
    full = sorted((_title(n)[0] or n for n in names), key=_eq_key)
    if short:
        eqs = [label.split(",")[0] for label in full]
        if len(set(eqs)) == len(eqs):
            return ", ".join(eqs)
    return "; ".join(full)


def _case_section(case: Any, figures: Mapping[tuple[str, str], Any]) -> list[str]:
    k = case.constants
    lines = [f"### {_case_title(case)}", ""]
    run = case.info
    lines.append(f"Run: {run.get('status')}, {run.get('samples')} samples to {run.get('t_final', 0):.3g} s (RK4). "
                 f"lambda_max(D_x) on the run = {k.lam_max_Dx:.4g} kg.")
    if case.mode == "bfnn":
        j = run.get("V1_jumps", {})
        lines.append(f"W* (which the paper does not give) is the least-squares fit of the true D_x, C_x, G_x onto the "
                     f"network regressors along the run. Nodes were added {j.get('count', 0)} times.")
    lines += ["", "| constant of (28) | paper | corrected |", "|---|---|---|",
              f"| decay rate gamma [1/s] | {k.gamma_paper:.4g} = min(2 k1i, 2 lambda_min(Kp)/lambda_max(D_x)) | "
              f"{k.gamma:.4g} = min(k1i, 2 lambda_min(Kp)/lambda_max(D_x)"
              + (", delta_j Gamma_j)" if case.mode == "bfnn" else ")") + " |",
              f"| offset nu | {k.nu_paper:.4g} = 1/2 sum \\|W*_j\\|^2 | {k.nu:.4g}"
              + (" = sum delta_j/2 \\|W*_j\\|^2" if case.mode == "bfnn" else " (no networks)") + " |"]
    vr = run.get("Vdot_over_V")
    if vr:
        lines += ["", f"Along the run, (dV1/dt)/V1 lies between {vr['min']:.3g} and {vr['max']:.3g} 1/s."]
    sections = list(dict.fromkeys(s for s, _ in case.checks))
    by: dict[str, dict[str, CheckResult]] = {}
    for s, c in case.checks:
        by.setdefault(c.name, {})[s] = c
    head = [SECTIONS.get(s, s) for s in sections]
    lines += ["", "| claim | eq. | kind | " + " | ".join(head) + " |", "|---|---|---|" + "---|" * len(head)]
    for name, cells in by.items():
        eq, words = _title(name)
        kind = KIND[next(iter(cells.values())).kind]
        lines.append(f"| {_esc(words)} | {eq} | {kind} | " + " | ".join(_esc(_cell(cells.get(s))) for s in sections)
                     + " |")
    notes = {c.details["note"] for _, c in case.checks if not c.holds and c.details.get("note")}
    lines += [""] + [f"Note: {_sentence(n)}" for n in sorted(notes)]
    fig = figures.get((case.name, case.mode))
    if fig is not None:
        name = Path(fig).name
        lines += ["", f"![V1 for {case.name}, {case.mode}]({name})", "",
                  f"Figure `{name}`: V1 along the run with the bound (30) for the paper's and the corrected "
                  f"constants (top, log scale); dV1/dt against the right-hand side -gamma V1 + nu of (28) for both "
                  f"(bottom): (28) holds where the blue curve stays below the black one."]
    return lines + [""]


def _simple_table(checks: list[CheckResult]) -> list[str]:
    lines = ["| claim | eq. | kind | result |", "|---|---|---|---|"]
    for c in checks:
        eq, words = _title(c.name)
        lines.append(f"| {_esc(words)} | {eq} | {KIND[c.kind]} | {_esc(_cell(c))} |")
    return lines


def _sentence(text: str) -> str:
    text = text.strip()
    return (text[:1].upper() + text[1:]).rstrip(".") + "."


def _eq_key(eq: str) -> tuple[int, str]:
    digits = "".join(ch if ch.isdigit() else " " for ch in eq).split()
    return (int(digits[0]) if digits else 999, eq)


def _short_case(case: Any) -> str:
    who = {"paper": "paper's gains", "high_gain": "high gain"}.get(case.name, f"gains '{case.name}'")
    return f"{who}, {'BFNN' if case.mode == 'bfnn' else 'exact model'}"


def _findings(report: Any) -> list[str]:
    """Every claim that fails somewhere, once: where, by how much, and why."""
    found: dict[str, list[str]] = {}
    notes: dict[str, dict[str, list[str]]] = {}
    kinds: dict[str, str] = {}
    groups = [("arm model", [("", c) for c in report.model]), ("barrier function", [("", c) for c in report.blf])]
    groups += [(_short_case(case), case.checks) for case in report.cases]
    for label, checks in groups:
        bad = [(s, c) for s, c in checks if not c.holds]
        by: dict[str, list[tuple[str, CheckResult]]] = {}
        for s, c in bad:
            by.setdefault(c.name, []).append((s, c))
            kinds[c.name] = c.kind
        for name, items in by.items():
            where = "; ".join(f"{SECTIONS.get(s, s) + ': ' if s else ''}{_amount(c)}{_where(c)}" for s, c in items)
            found.setdefault(name, []).append(f"{label} ({where})")
            for note in dict.fromkeys(c.details["note"] for _, c in items if c.details.get("note")):
                notes.setdefault(name, {}).setdefault(_sentence(note), []).append(label)
    order = sorted(found, key=lambda n: (kinds[n] != "property", _eq_key(_title(n)[0])))
    lines = []
    for name in order:
        eq, words = _title(name)
        why = WHY.get(name) or ("this must hold for a correct model and implementation: an error of the model or "
                                "of this library." if kinds[name] == "property" else "")
        extra = "".join(f" For {' and '.join(who)}: {note}" for note, who in notes.get(name, {}).items())
        lines.append(f"- **{eq}: {words}** ({KIND[kinds[name]]}). Fails for {'; '.join(found[name])}. "
                     f"Why: {_sentence(why)}{extra}")
    return lines or ["Nothing fails."]


def markdown_summary(report: Any, figures: Mapping[tuple[str, str], Any] | None = None) -> str:
    """The whole ``stability_summary.md`` text.

    Parameters
    ----------
    report : StabilityReport
        The checks.
    figures : mapping, optional
        ``(gain set, model) -> path`` from :func:`write_figures`; each case then shows its figure.

    Returns
    -------
    str
        Markdown.
    """
    from ..diagram import PAPER_DEFAULTS
    figures = dict(figures or {})
    cfg = report.config
    scen = {**PAPER_DEFAULTS, **cfg.get("overrides", {})}
    lines = ["# Stability of the BFNN impedance controller: Section III of the paper checked", "",
             _verdict(report), "",
             "Exit code of `bfnn check`: " + (f"{report.exit_code} (an error)" if report.exit_code else
                                               "0 (a wrong statement of the paper is a finding, not an error)") + ".",
             "", "## What fails, and why", ""]
    lines += _findings(report)
    lines += ["", "Everything else in the tables below holds.", "", "## What is checked", "",
              "Section III proves that the controller keeps the Cartesian tracking error z1 = x - x_r inside the "
              "barrier |z1_i| < mu_i and bounds it: with the Lyapunov function V1 of (24) (the barrier function of "
              "z1, the kinetic-energy-like term 1/2 z2^T D_x z2 of the velocity error z2 = xdot - alpha1, and the "
              "network weight errors), it shows dV1/dt <= -gamma V1 + nu (28), hence the bound (30) on V1 and (31) "
              "on z1. Each step is checked here: CasADi differentiates V1 exactly along the closed loop (arm, wall, "
              "impedance reference, control law (21), adaptive laws (26)) and the result is compared, term by term, "
              "with the paper's equations, at random states and along simulated runs.", "",
              "Kinds of claim:", "",
              "- **must hold**: a fact of the model or of the corrected derivation; a failure is an error of the "
              "model or of this library (it makes the exit code 1);",
              "- **the paper, as printed**: a statement exactly as the paper writes it; a failure is a finding "
              "about the paper;",
              "- **corrected form**: our corrected statement, which still rests on a hypothesis a run may violate;",
              "- **hypothesis of the proof**: an assumption the proof makes and a run may or may not satisfy.", "",
              "Where a claim is checked (the columns of the tables):", ""]
    lines += [f"- **{k}**: {v};" for k, v in SECTION_LEGEND.items()]
    lines += ["", "A margin or error is relative (to the size of the terms compared) unless a unit is given; "
              "\"violated by 83 %\" means the inequality misses by 83 % of the size of its terms. An identity "
              "holds when its relative error is below its tolerance (1e-12 to 1e-9, given in stability.json). "
              "Symbols are explained under Notation at the end.", "",
              f"Settings: RK4, dt = {cfg.get('dt_s', math.nan):g} s, {cfg.get('t_final_s', math.nan):g} s per run, "
              f"{cfg.get('n_points', '?')} random states per family (seed {cfg.get('seed', 0)}), Table I arm, "
              f"wall k_w = {scen['k_w']:g} N/m at x_w = {scen['x_w']:g} m, barrier mu = "
              f"{', '.join(f'{m:g}' for m in np.broadcast_to(np.asarray(scen['mu'], float), (2,)))} m.", "",
              "## Model of the arm (Table I)", ""]
    lines += _simple_table(report.model)
    lines += ["", "## Barrier Lyapunov function (18)-(21)", ""]
    lines += _simple_table(report.blf)
    lines += ["", "## The Lyapunov argument (23)-(31), per gain set and controller", ""]
    for case in report.cases:
        lines += _case_section(case, figures)
    lines += ["## Notation", "",
              "x, x_r, x_d: end-effector position, compliant reference (5), desired path (33) [m]; z1 = x - x_r (15); "
              "alpha1 the virtual control (20); z2 = xdot - alpha1 (16); K1 = diag(k11, k12), Kp, Kr the gains of "
              "(20), (21); V_i the barrier function of z1_i (18); V1 the Lyapunov function (24); gamma, nu the rate "
              "and offset of (28); W_j, W*_j, W~_j = W_j - W*_j the weights, ideal weights and weight errors of the "
              "networks for D_x, C_x, G_x; Gamma_j, delta_j the adaptation gain and sigma-modification of (26); E_x "
              "the approximation error of the networks (22); s(z2) = sgn(z2) or tanh(z2/eps).", "",
              "## Identifiers in stability.json", "",
              "| identifier | claim as checked |", "|---|---|"]
    legend: dict[str, str] = {}
    for _, c in report.all_checks():
        legend.setdefault(c.name, c.claim)
    lines += [f"| `{n}` | {claim.replace('|', chr(92) + '|')} |" for n, claim in legend.items()]
    lines += ["", "Sections: `trajectory` = along the run, `states:generic`, `states:z2_zero`, `states:weights_only` = "
              "the random-state families above; kinds `property`, `paper`, `corrected`, `assumption` = must hold, "
              "the paper as printed, corrected form, hypothesis of the proof."]
    return "\n".join(lines)
