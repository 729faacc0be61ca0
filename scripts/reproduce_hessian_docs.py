"""Markdown of scripts/reproduce_hessian.py: docs/results/hessian.md and parameter-free.md.

Verdict rules (stated in the documents): a thesis number is "reproduced" when it lies in
the measured mean ± 1.96 standard errors; a spread or ratio claim by the rule in its row.
"""

from __future__ import annotations

import math
from pathlib import Path

from lrsel.records import atomic_write_text

# Our own VGBP measurements (docs/results/vgbp.md, scripts/reproduce_vgbp.py): final return
# (mean of the last 10 % of 200 trials) with its 95 % CI, and repetitions.
VGBP_MD = {
    "0.5": (-1164, -1206, -1122, 20),
    "0.001": (-3529, -3874, -3184, 10),
    "0.01": (-2960, -3142, -2778, 10),
    "0.1": (-2163, -2280, -2046, 10),
    "1": (-1158, -1207, -1109, 10),
    "10": (-1387, -1492, -1282, 10),
}


def _ci(mean, std, n):
    half = 1.96 * std / math.sqrt(n)
    return mean - half, mean + half


def _within(value, mean, std, n) -> bool:
    lo, hi = _ci(mean, std, n)
    return lo <= value <= hi


THESIS_5_2 = {  # Table 5-2: (mean, std) of "the largest eigenvalue"; −6.43^3 read as ·10³
    "vanilla_star": (-6.43e3, 9.89e4),
    "vanilla_zero": (3.12e3, 4.55e4),
    "natural_star": (-4.14e3, 2.47e4),
    "natural_zero": (-8.44e3, 5.13e4),
}
_ROWS_5_2 = (
    ("vanilla_star", "ϑ*", "VAC, J = F w"),
    ("vanilla_zero", "0", "VAC, J = F w"),
    ("natural_star", "ϑ*", "NAC, J = w"),
    ("natural_zero", "0", "NAC, J = w"),
)


def _g2(pair) -> str:
    return " ± ".join("—" if x is None else f"{x:.2g}" for x in pair)


def _g(x: float) -> str:
    return f"{x:.3g}"


def bfgs_rows(res: dict) -> list[str]:
    """The C5.6 and C5.7 rows of the claims table."""
    bp = res.get("bfgs_pend") or {}
    bf = res["bfgs"]
    quad = (
        f"on the n = 5 quadratic with gradient noise 0.1 and steps of 5 % of x the mean "
        f"relative change per update is {bf['0.1']['first10_change']:.2g} over the first "
        f"10 and {bf['0.1']['last10_change']:.2g} over the last 10 of "
        f"{bf['0.1']['updates']} updates (noise 0: {bf['0.0']['last10_change']:.2g})"
    )
    if not bp:
        return [
            "| C5.6 BFGS largest eigenvalues (Table 5-2) | −6.43·10³ ± 9.89·10⁴ … | pending "
            "(not run) | pending |",
            f'| C5.7 BFGS "does not converge at all" | qualitative | pending on the pendulum; '
            f"{quad} | mechanism shown |",
        ]
    ok_all, parts, conv = True, [], []
    for key, th, what in _ROWS_5_2:
        if key not in bp:
            continue
        t = bp[key]["plus"]
        m, sd = t["lam_absmax"]
        cv = sd / abs(m) if m else float("inf")
        sign = 0 < t["absmax_positive"] < 1
        ok = cv > 3 and sign and t["negative_definite"] < 0.1
        ok_all &= ok
        parts.append(f"{what} at ϑ = {th}: {_g(m)} ± {_g(sd)} (std/|mean| {cv:.2g}, "
                     f"λ_absmax > 0 in {t['absmax_positive']:.0%}, negative definite in "
                     f"{t['negative_definite']:.0%})")  # fmt: skip
        conv.append(
            (
                what,
                th,
                t["change_ratio_median"],
                t.get("last_quarter_change_median"),
                t.get("last_quarter_below_5pct"),
                t.get("norm_median"),
            )
        )
    n = next(iter(bp.values()))["reps"]
    verdict = "reproduced" if ok_all else "differs"
    c57 = all(c[2] is not None and c[2] >= 0.5 for c in conv)
    conv_txt = "; ".join(
        f"{w} at ϑ = {th}: ratio {r:.2g}, last-quarter change {lq:.2g} (< 5 % in {sh:.0%} of "
        f"the runs), final ‖H̃‖_F {nm:.3g}"
        for w, th, r, lq, sh, nm in conv
        if r is not None and lq is not None
    )
    return [
        f"| C5.6 BFGS largest eigenvalues (Table 5-2), {n} one-trial runs per row, H₀ = I | "
        f"−6.43·10³ ± 9.89·10⁴ … (table below) | λ_absmax mean ± std: {'; '.join(parts)} | "
        f"{verdict} (rule of THESIS-AC: std/|mean| > 3, the sign changes across runs, "
        "< 10 % negative definite; for every row) |",
        f'| C5.7 BFGS "does not converge at all" | qualitative | c_k = ‖H̃_(k+1) − H̃_k‖/‖H̃_k‖ '
        "along each trial without the first update (which replaces H₀ = I, ‖I‖_F = 10); "
        "medians over the runs of: the mean c in the second half of the updates over the "
        f"first half (ratio), and the mean c over the last quarter: {conv_txt}; {quad} | "
        f"{'reproduced' if c57 else 'differs'} (rule: median ratio ≥ 0.5) |",
    ]


def table_5_2_section(res: dict) -> list[str]:
    bp = res.get("bfgs_pend") or {}
    if not bp:
        return []
    n = next(iter(bp.values()))["reps"]
    lines = [
        "## Table 5-2: BFGS along VAC's and NAC's own actor updates",
        "",
        "As in 5-2-1: from ϑ₀ (0 or ϑ*) one trial of regular `vac-lstd` (tuned: α_a = 0.3, "
        "η_F = 0.9, λ = 0.6, η_c = 0.99) or `nac-lstd` (Table 4-4: normalised, α_a = 0.3, "
        "λ = 0.85, η_c = 0.95), fixed actor step; BFGS (5-19, 5-20) with Δϑ the actor's own "
        "step and J the gradient it steps on (F w, resp. w), one update per actor update, "
        f"H₀ = I as printed (and H₀ = −I, THESIS-AC §4.5's variant). {n} one-trial runs per "
        "row (the thesis: 100), seed 52, repetitions 0 … n−1 (`lrsel/bfgs_along.py`, "
        "`bfgs_trial` in the script). Mean ± sample std over the runs; the thesis' "
        '"largest eigenvalue" is ambiguous, so both readings are given.',
        "",
        "| ϑ₀ | gradient | thesis mean ± std | λ_absmax (largest magnitude, signed) | 95 % CI "
        "of the mean | thesis in CI? | thesis std / ours | λ_max (algebraic) | λ_absmax > 0 | "
        "negative definite | updates per trial, mean [min, max] | H₀ = −I: λ_absmax; "
        "negative definite |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, th, what in _ROWS_5_2:
        if key not in bp:
            continue
        b = bp[key]
        t, tm = b["plus"], b["minus"]
        m, sd = t["lam_absmax"]
        lo, hi = _ci(m, sd, t["n"])
        tmean, tsd = THESIS_5_2[key]
        inside = "yes" if lo <= tmean <= hi else "no"
        u = b["updates"]
        lines.append(
            f"| {th} | {what} | {_g(tmean)} ± {_g(tsd)} | {_g(m)} ± {_g(sd)} | {_g(lo)} .. "
            f"{_g(hi)} | {inside} | {tsd / sd:.2g} | {_g(t['lam_max'][0])} ± "
            f"{_g(t['lam_max'][1])} | "
            f"{t['absmax_positive']:.0%} | {t['negative_definite']:.0%} | {u[0]:.1f} "
            f"[{u[1]}, {u[2]}] | {_g(tm['lam_absmax'][0])} ± {_g(tm['lam_absmax'][1])}; "
            f"{tm['negative_definite']:.0%} |"
        )
    lines += [
        "",
        "Why H₀ = I is (almost) never negative definite here: each BFGS update changes H̃ "
        "only in the plane of q and H̃Δx, so after K updates at least 100 − 2K of the 100 "
        "eigenvalues are still exactly 1 (`tests/test_bfgs_along.py`). A trial with fewer "
        "than 50 actor updates (here "
        + ", ".join(
            f"{w.split(',')[0]} at ϑ = {th}: {bp[k]['share_2k_below_n']:.0%}"
            for k, th, w in _ROWS_5_2
            if k in bp and "share_2k_below_n" in bp[k]
        )
        + ' of the trials) therefore keeps λ_max ≥ 1, so a negative "largest eigenvalue" in '
        "the thesis' table must be the one of largest magnitude — the λ_absmax column is "
        "the comparable one. What BFGS learns about the Hessian is confined to the ≤ 2K "
        "directions the trial's steps and gradient changes span. With H₀ = −I the untouched "
        "eigenvalues are −1 instead, so that variant is negative definite whenever the "
        "learned directions are — it changes the definiteness, not the spread.",
        "",
        "How it compares: the thesis' qualitative findings hold in every row — the spread is "
        "many times the mean, the sign of the largest eigenvalue changes from run to run, "
        "no estimate from H₀ = I is negative definite, and the estimate keeps changing "
        "(C5.7). The sizes differ: the eigenvalues scale like ‖q‖/‖Δϑ‖, the change of "
        "the gradient over the length of the step. NAC steps a fixed length α_a = 0.3 "
        "(normalised) whatever ‖w‖, so large and noisy w give large eigenvalues; VAC steps "
        "α_a F w, so its ratio is the relative change of F w itself. The thesis' VAC rows "
        "are as large as its NAC rows; ours are not (see the std ratio column) — the text "
        "does not say enough (e.g. the scale of its F) to tell why.",
        "",
    ]
    return lines


def asp_chi_row(res: dict) -> list[str]:
    """C5.9's "χ = 0.1 is the best trade-off" at ϑ*: the change at the end and the
    eigenvalues for χ = 0.03, 0.1, 0.3, and λ_max·χ (constant if δG is noise: a curvature
    estimate would not depend on χ, noise divided by 2χ falls like 1/χ)."""
    chis = dict(res.get("asp_chi") or {})
    if res.get("asp_star"):
        chis["0.1"] = res["asp_star"]
    chis = sorted(((float(k), v) for k, v in chis.items() if v), key=lambda kv: kv[0])
    if len(chis) < 2:
        return []
    parts = [
        f"χ = {c:g} ({v['seeds']} seed{'s' if v['seeds'] > 1 else ''}): change at the end "
        f"{v['change_at_end'][0]:.2g}, λ_max {_g(v['lam_max'][0])}, λ_min "
        f"{_g(v['lam_min'][0])}, λ_max·χ {v['lam_max'][0] * c:.2g}"
        for c, v in chis
    ]
    prod = [v["lam_max"][0] * c for c, v in chis]
    noise = max(prod) / min(prod) < 1.5 and chis[0][1]["lam_max"][0] > chis[-1][1]["lam_max"][0]
    verdict = (
        "not testable as stated: the eigenvalues fall like 1/χ (λ_max·χ within a factor 1.5 "
        "over a tenfold χ), so the estimate is the gradient noise over 2χ at every χ, not the "
        "curvature"
        if noise
        else "not judged (no true Hessian on the pendulum)"
    )
    return [
        f"| C5.9 χ = 0.1 the best trade-off (smaller: slower, larger: poorer), ASP at ϑ*, "
        f"{chis[0][1]['iterations']} iterations | qualitative | {'; '.join(parts)} | "
        f"{verdict} |"
    ]


def asp_seed_rows(res: dict) -> list[str]:
    """C5.9 over seeds at ϑ* and at ϑ = 0 (spread over seeds), and the χ row."""
    out = []
    for key, where in (("asp_star", "ϑ*"), ("asp_zero", "ϑ = 0")):
        a = res.get(key)
        if not a:
            if key == "asp_star":
                out.append("| C5.9 ASP at ϑ* over seeds | ≈200 iterations; not negative "
                           "definite | pending (not run) | pending |")  # fmt: skip
            continue
        conv = [c for c in a["converged"] if c is not None]
        conv_txt = (
            f"in {len(conv)} of {a['seeds']} seeds (at {', '.join(map(str, conv))})"
            if conv
            else f"in none of {a['seeds']} seeds within {a['iterations']}"
        )
        nd = a["negative_definite"]
        fast = bool(conv) and len(conv) == a["seeds"] and max(conv) <= 300
        end = a["change_at_end"][0]
        k5 = "" if end is None else f" (≈ {a['iterations'] * end / 0.05:.0f} at a 1/k decay)"
        ch = a.get("change_at") or {}
        ch_txt = "".join(
            f"at k = {k}: {_g2(v)}, " for k, v in ch.items() if v[0] is not None and k != "200"
        )
        out.append(
            f"| C5.9 ASP at {where}, χ = {a['chi']}, {a['iterations']} iterations, "
            f"{a['seeds']} seeds (mean ± std over seeds) | converges in ≈200 iterations; not "
            f"negative definite | λ_max {_g(a['lam_max'][0])} ± {_g(a['lam_max'][1])}, λ_min "
            f"{_g(a['lam_min'][0])} ± {_g(a['lam_min'][1])}, λ_absmax "
            f"{_g(a['lam_absmax'][0])} ± {_g(a['lam_absmax'][1])}; ‖H̃_k − H̃_(k−20)‖/‖H̃_k‖ "
            f"{ch_txt}at the end {_g2(a['change_at_end'])}, below 5 % "
            f"{conv_txt}{k5}; negative definite in {nd:.0%} of seeds | not negative definite: "
            f"{'reproduced' if nd == 0 else 'differs'}; converges in ≈200: "
            f"{'reproduced' if fast else 'differs'} (rule: below 5 % by iteration 300 in "
            "every seed) |"
        )
    return out + asp_chi_row(res)


def asp_row(res: dict) -> str:
    if "asp_pend" not in res:
        return ("| C5.9 ASP on the pendulum at ϑ* | ≈200 iterations; not negative definite | "
                "pending | pending |")  # fmt: skip
    a = res["asp_pend"]
    e = a["eig"]
    conv = a["first_change_below_5pct"] or f"— (not within {a['iterations']})"
    nd = e["lam_max"][0] < 0
    verdict = "negative definite: differs" if nd else "not negative definite: reproduced"
    return (
        f"| C5.9 ASP on the pendulum at ϑ = 0, seed 0, χ = {a['chi']}, one-trial "
        f"LSTD-Q vanilla gradients at ϑ ± χΓ | converges in ≈200 iterations; not negative "
        f"definite | ‖H̃_k − H̃_(k−20)‖/‖H̃_k‖ < 5 % first at iteration {conv}; at the end "
        f"{a['change_at_end'] or float('nan'):.2g}; λ_max {e['lam_max'][0]:.3g}, λ_min "
        f"{e['lam_min'][0]:.3g} "
        f"after {a['iterations']} iterations | {verdict} |"
    )


def h2_star_row(res: dict) -> str:
    if "h2_star" not in res:
        return "| C5.5 H₂ at ϑ* (not in the thesis) | | pending | |"
    h = res["h2_star"]
    ab = h["lam_absmax"]
    return (
        f"| H₂ at ϑ* with Monte-Carlo values (not in the thesis; {h['trials']} trials) | | "
        f"λ_absmax {ab[0]:.3g} ± {ab[1]:.3g}; median cond {h['cond_median']:.2g}; α = "
        f"1/|λ_absmax| = {h['eig_step'][0]:.3g} ± {h['eig_step'][1]:.2g} | |"
    )


def star_row(res: dict, key: str, claim: str, value: float) -> str:
    """The ϑ* row of C5.1, or 'pending' while no VAC-learned ϑ* exists."""
    if key not in res:
        return f"| {claim} | {value} | pending (needs the VAC-learned ϑ*) | pending |"
    e = res[key]["printed"]["eig"]
    m, sd, n = e["lam_max"][0], e["lam_max"][1], e["n"]
    lo, hi = _ci(m, sd, n)
    mb, sdb = e["lam_absmax"]
    lob, hib = _ci(mb, sdb, n)
    ok = "reproduced" if lo <= value <= hi else "differs"
    okb = "reproduced" if lob <= value <= hib else "differs"
    return (
        f"| {claim} ({n} one-trial estimates) | {value} | algebraic λ_max {m:.3g} (95 % CI "
        f"{lo:.3g} .. {hi:.3g}); largest magnitude {mb:.3g} ± {sdb:.3g} ({lob:.3g} .. "
        f"{hib:.3g}); negative definite in {e['negative_definite']:.0%}; gradient spread "
        f"{res[key]['printed']['grad']['to_mean_std_deg']:.1f}° | algebraic: {ok}; by "
        f"magnitude: {okb} |"
    )


def write_hessian_md(res: dict, path: Path, cmd: str) -> None:
    h, h2, asp, lq, bf = res["hmdp"], res["h2"], res["asp"], res["lq"], res["bfgs"]
    pr, ka = h["printed"], h["kakade"]
    n = pr["eig"]["n"]
    lines = [
        "# Policy Hessians (thesis chapter 5): our measurements beside the thesis' claims",
        "",
        f"Generated by `{cmd}` (estimators in `lrsel/hessians.py`, step rules in "
        "`lrsel/steps.py`). Repetition counts are in each row. A thesis number counts as "
        "reproduced when it lies in our mean ± 1.96 standard errors.",
        "",
        (
            "ϑ* is the policy of one `vac-lstd` repetition (seed 0) after 200 trials with its "
            'tuned parameters (the thesis\' "optimal policy vector learned with regular VAC"; '
            f"its final return {res.get('theta_star_return', float('nan')):.0f}; learned before "
            "`vac-lstd` moved to the factored LSTD-Q mode, which agrees with the per-step "
            "mode to rounding; stored in `vac-lstd_theta-star/rep-000.agent`, reused, not "
            "relearned). The fixed-policy estimates use the per-step mode. "
            + (
                ""
                if res.get("bfgs_pend") and res.get("asp_star")
                else "Still **pending** (not run yet): "
                + ", ".join(
                    x
                    for x, k in (
                        ("BFGS along VAC/NAC updates (C5.6, C5.7)", "bfgs_pend"),
                        ("ASP at ϑ*", "asp_star"),
                    )
                    if not res.get(k)
                )
                + ". "
            )
            if "hmdp_star" in res
            else "The actor-critic agents are not on main yet. What needs a *learning* VAC "
            "is **pending** and runs once `vac-lstd` is registered: ϑ* (the VAC-learned "
            "policy, so every ϑ* row) and BFGS along VAC/NAC updates (C5.6, C5.7). "
        )
        + "Measured at "
        "ϑ = 0 (and at ϑ* where a row says so) with a fixed Gaussian policy (σ = 1, the "
        "10×10 RBFs of Table 4-2, 100 "
        "parameters): HMDP; H₂ with Monte-Carlo values and with the critic's V; one-trial "
        "gradients of VAC's critic (LSTD-Q(λ) over [φ_c; ψ], λ = 0.6, A₀ = 10⁻³I, F = Φ/N: "
        "the thesis' `NonUpdateVAC`, built in the script from `lrsel.critics.LstdQCritic`); "
        "ASP on those gradients; ASP on the n = 5 quadratic; and the scalar "
        "linear-quadratic problem of F6. Along regular (learning) `vac-lstd` and `nac-lstd` "
        "runs: BFGS, Table 5-2.",
        "",
        "## Table 5-1 (HMDP) and the H₂ experiment, ϑ = 0",
        "",
        "| quantity | thesis | measured (printed γ placement) | measured (Kakade's) |",
        "|---|---|---|---|",
    ]

    def ms(x):
        return f"{x[0]:.3g} ± {x[1]:.3g}"

    lines += [
        f"| λ_max of H (algebraic), mean ± std over {n} one-trial estimates | −23 | "
        f"{ms(pr['eig']['lam_max'])} | {ms(ka['eig']['lam_max'])} |",
        f'| λ_absmax of H (largest magnitude, signed) | ("largest" is ambiguous) | '
        f"{ms(pr['eig']['lam_absmax'])} | {ms(ka['eig']['lam_absmax'])} |",
        f'| fraction of negative definite estimates | "not negative definite" | '
        f"{pr['eig']['negative_definite']:.2f} | {ka['eig']['negative_definite']:.2f} |",
        f"| gradient angle spread: std of the angle to the mean direction (M8) | 86 (units "
        f"not printed) | {pr['grad']['to_mean_std_deg']:.1f}° | "
        f"{ka['grad']['to_mean_std_deg']:.1f}° |",
        f"| gradient angle spread: std of all pairwise angles (M8) | | "
        f"{pr['grad']['pairwise_std_deg']:.1f}° | {ka['grad']['pairwise_std_deg']:.1f}° |",
        f"| mean angle to the mean direction | | {pr['grad']['to_mean_mean_deg']:.1f}° | "
        f"{ka['grad']['to_mean_mean_deg']:.1f}° |",
        f"| ‖g‖, mean ± std | | {h['printed']['grad']['norm_mean']:.3g} ± "
        f"{h['printed']['grad']['norm_std']:.3g} | {ka['grad']['norm_mean']:.3g} ± "
        f"{ka['grad']['norm_std']:.3g} |",
        "",
        f"HMDP: {n} single trials of {h['steps']} steps at ϑ = 0, γ = 0.97 (Algorithm 5.1; "
        "'printed' discounts the new term, z ← γ(z + ψ); 'Kakade' uses z ← γz + ψ).",
        "",
    ]
    lmx, lab = pr["eig"]["lam_max"], pr["eig"]["lam_absmax"]
    c51 = _within(-23, lmx[0], lmx[1], n)
    c51b = _within(-23, lab[0], lab[1], n)
    cv = abs(lmx[1] / lmx[0]) if lmx[0] else float("inf")
    cvb = abs(lab[1] / lab[0]) if lab[0] else float("inf")
    c53 = pr["eig"]["negative_definite"] < 0.1 and max(cv, cvb) > 1
    spread = pr["grad"]["to_mean_std_deg"]
    lines += [
        "| claim | thesis | measured | verdict |",
        "|---|---|---|---|",
        f"| C5.1 HMDP mean largest eigenvalue at ϑ = 0 | −23 | algebraic λ_max {lmx[0]:.3g} "
        f"(95 % CI {_ci(lmx[0], lmx[1], n)[0]:.3g} .. {_ci(lmx[0], lmx[1], n)[1]:.3g}); "
        f"largest magnitude {lab[0]:.3g} ({_ci(lab[0], lab[1], n)[0]:.3g} .. "
        f"{_ci(lab[0], lab[1], n)[1]:.3g}) | algebraic: {'reproduced' if c51 else 'differs'}"
        f"; by magnitude: {'reproduced' if c51b else 'differs'} |",
        star_row(res, "hmdp_star", "C5.1 at ϑ*", -22),
        f"| C5.2 HMDP gradient spread at ϑ = 0 | 86 | {spread:.1f}° (to the mean), "
        f"{pr['grad']['pairwise_std_deg']:.1f}° (pairwise) | "
        f"{'reproduced (within 15 %)' if abs(spread - 86) <= 0.15 * 86 else 'differs'} |",
        f'| C5.3 HMDP not negative definite; λ_max has "extremely high variance" | '
        f"qualitative | negative definite in {pr['eig']['negative_definite']:.0%}; "
        f"std/|mean| = {cv:.2g} (algebraic λ_max), {cvb:.2g} (λ_absmax, which changes "
        f"sign) | {'reproduced' if c53 else 'differs'} (rule: < 10 % negative definite and "
        "std/|mean| > 1 in either reading) |",
        f"| C5.4 HMDP's gradient spread ≫ VAC's 2.7° and NAC's 13.3° | ordering | "
        f"{spread:.1f}° vs the thesis' 2.7° / 13.3° | "
        f"{'reproduced against the thesis values' if spread > 3 * 13.3 else 'differs'} |",
    ]
    if "vac_grad" in res:
        vg = res["vac_grad"]
        nat, van = vg["natural"]["to_mean_std_deg"], vg["vanilla"]["to_mean_std_deg"]
        ok = nat >= 3 * van and 13.3 / 2 <= nat <= 26.6 and 2.7 / 2 <= van <= 5.4
        c417 = "reproduced" if ok else "differs"
        lines.append(
            f"| C4.17 gradient spread at ϑ = 0, one-trial LSTD-Q estimates: natural 13.3°, "
            f"vanilla 2.7° | 13.3°; 2.7° (ratio 4.9) | natural {nat:.1f}°, vanilla {van:.1f}° "
            f"(pairwise {vg['natural']['pairwise_std_deg']:.1f}°, "
            f"{vg['vanilla']['pairwise_std_deg']:.1f}°), ratio {nat / van:.2g}; "
            f"{vg['trials']} trials | {c417} (rule: natural ≥ 3× vanilla, each within a "
            "factor 2 of the thesis) |"
        )
        lines.append(
            f"| C5.4 with our own VAC/NAC spreads | ordering | HMDP {spread:.1f}° vs "
            f"natural {nat:.1f}° and vanilla {van:.1f}° | "
            f"{'reproduced' if spread > 2 * max(nat, van) else 'differs'} (rule: > 2×) |"
        )
    if "h2_critic" in res:
        hc = res["h2_critic"]
        ab2, cv3 = hc["lam_absmax"], abs(hc["lam_absmax"][1] / hc["lam_absmax"][0])
        size = "reproduced" if _within(-412, ab2[0], ab2[1], hc["trials"]) else "differs in size"
        lines.append(
            f"| C5.5 with VAC's critic V (as in 5-1-3), {hc['trials']} one-trial estimates | "
            f"−412; ≈ 0 | λ_absmax {ms(ab2)} (CV {cv3:.1%}); |λ|_min "
            f"{hc['abs_min'][0]:.2g}; median cond {hc['cond_median']:.2g}; α = 1/|λ_absmax| = "
            f"{ms(hc['eig_step'])} | {size}"
            f"{'; stable (CV < 10 %)' if cv3 < 0.1 else '; not stable (CV ≥ 10 %)'}"
            f"{'; badly conditioned' if hc['cond_median'] > 1e6 else ''} |"
        )
    ab = h2["lam_absmax"]
    n2 = h2["trials"]
    cv2 = abs(ab[1] / ab[0])
    lines += [
        f'| C5.5 H₂ at ϑ = 0, Monte-Carlo values: λ_absmax −412, smallest ≈ 0, "very '
        f'stable" | −412; ≈ 0 | λ_absmax {ms(ab)} (CV {cv2:.1%}); |λ|_min '
        f"{h2['abs_min'][0]:.2g}; median cond {h2['cond_median']:.2g}; negative definite "
        f"in {h2['negative_definite']:.0%} | "
        f"{'reproduced' if _within(-412, ab[0], ab[1], n2) else 'differs in size'}"
        f"{'; stable (CV < 10 %)' if cv2 < 0.1 else ''}"
        f"{'; badly conditioned (cond > 10⁶)' if h2['cond_median'] > 1e6 else ''} |",
        h2_star_row(res),
        f"| F2/F7 eigenvalue step from H₂, α = 1/|λ_absmax| | ≈ 1/412 = 2.4·10⁻³ | "
        f"{ms(h2['eig_step'])} | VAC with this step: `docs/results/parameter-free.md` |",
        *bfgs_rows(res),
    ]
    pl, fb = asp["plain"], asp["feedback"]
    lines += [
        f"| C5.8 ASP on y = ½xᵀIx, n = 5, noise 0.1, χ = 0.1: reasonable eigenvalues within "
        f"≈100 gradient evaluations | tolerance max|λ−1| < 0.3 (THESIS-AC) | median "
        f"{pl['50'][0]:.2f} after 100 evaluations (50 iterations), {pl['100'][0]:.2f} after "
        f"100 iterations, {pl['200'][0]:.2f} after 200 | "
        f"{'reproduced' if min(pl['50'][0], pl['100'][0]) < 0.3 else 'not within 0.3 at ≈100'}"
        f" (with Spall's feedback: {fb['100'][0]:.2f} after 100 iterations) |",
        asp_row(res),
        *asp_seed_rows(res),
        "",
        f"H₂: {n2} trials of {h2['steps']} steps (3 s; the thesis used one 4 s trial — the "
        "task's time limit is 3 s) at ϑ = 0 with rewards + 150 (5-16; the lowest shifted "
        f"reward seen was {h2['min_shifted_reward']:.1f} > 0). The critic row follows 5-1-3: "
        "Ṽ(s_k) = max(θ_kᵀφ_c(s_k), 0) of the LSTD-Q critic learning the shifted rewards in "
        "the same trial (5-17). The Monte-Carlo row uses instead the return of the shifted "
        "rewards from s_k rescaled to an infinite horizon, G_k/(1 − γ^{T−k}). H₂ = "
        "(1/k) Σ Ṽ ∂²ln π keeps the 1/σ² of (5-15) (σ = 1, so it equals (5-18)). C4.17 and "
        "C5.9 use one-trial LSTD-Q estimates (fresh critic per trial) at ϑ = 0, C5.9 also at "
        "ϑ*. ASP averages its per-iteration estimates with equal weights (5-21), so the "
        "20-iteration change falls like 20/k times the noise of one estimate relative to "
        "the mean (the rows give the k at which 5 % is reached if it keeps falling so).",
        "",
        *table_5_2_section(res),
        f"## ASP on the n = 5 quadratic (C5.8), median [IQR] of max|λ − 1| over "
        f"{asp['seeds']} seeds",
        "",
        "| iterations (gradient evaluations) | plain ASP (5-21) | with Spall's feedback |",
        "|---|---|---|",
    ]
    for k in ("25", "50", "100", "200", "400"):
        lines.append(
            f"| {k} ({2 * int(k)}) | {pl[k][0]:.3f} [{pl[k][1]:.3f}, {pl[k][2]:.3f}] | "
            f"{fb[k][0]:.3f} [{fb[k][1]:.3f}, {fb[k][2]:.3f}] |"
        )
    lines += [
        "",
        "The error of plain ASP falls like 1/√k: the off-diagonal products Γ_iΓ_j of each "
        "perturbation add an error of size 1 per entry and iteration, larger than the noise "
        "term (0.1·√2/(2χ) ≈ 0.71). Spall's feedback removes the first.",
        "",
        "## F6: the scalar linear-quadratic problem (closed forms)",
        "",
        "s' = 0.9 s + 0.5 u, u ~ 𝒩(ϑ₁ s + ϑ₂, 0.5²), r = −s'² − 0.1 u², s₀ = 1, "
        f"K = {lq['K']} steps, ϑ = (−0.4, 0.2); γ = 1 in HMDP, so E[H] = ∇²J/K exactly. "
        "Targets: ∇²J by central differences of the closed-form J; the finite-horizon H₂ "
        "(5-12) from the backward value recursion and Gaussian moments; for Gauss–Newton "
        "∇J∇Jᵀ. Relative Frobenius error of the mean estimate:",
        "",
        "| trajectories | HMDP vs ∇²J/K | H₂ (return-to-go weights) vs H₂/K | Gauss–Newton vs "
        "∇J∇Jᵀ/K² |",
        "|---|---|---|---|",
    ]
    for r in lq["rows"]:
        lines.append(
            f"| {r['trajectories']} | {r['hmdp']:.3f} | {r['h2']:.3f} | {r['gauss_newton']:.3f} |"
        )
    te, he = lq["true_eigs"], lq["h2_eigs"]
    lines += [
        "",
        f"Eigenvalues of ∇²J/K: {te[0]:.3g}, {te[1]:.3g} (negative definite at this ϑ"
        f"); of H₂/K: {he[0]:.3g}, {he[1]:.3g} — with negative rewards H₂ is "
        "positive semidefinite, the opposite sign (hence the thesis' +150 shift); Gauss–Newton "
        "is rank 1 and positive semidefinite, so neither approximation is the Hessian here.",
        "",
        "BFGS with exact gradients and exact line searches recovers a quadratic's Hessian "
        "after n steps (tests/test_hessians.py). On y = ½xᵀIx with H₀ = I — the true Hessian, "
        "so every change is caused by gradient noise — 50 updates along steps of 5 % of x:",
        "",
        "| gradient noise | eigenvalues after 50 updates (true: all 1) | mean change, first 10 "
        "| last 10 |",
        "|---|---|---|---|",
    ]
    for k, v in bf.items():
        lines.append(
            f"| {k} | {', '.join(f'{x:.3g}' for x in v['eigs'])} | "
            f"{v['first10_change']:.3g} | {v['last10_change']:.3g} |"
        )
    atomic_write_text(path, "\n".join(lines) + "\n")


def _fmt(st: dict | None, key: str = "final") -> str:
    if st is None:
        return "not run"
    ci = st["ci"] if key == "final" else st["auc_ci"]
    return f"{st[key]:.0f} ({ci[0]:.0f} .. {ci[1]:.0f})"


def _overlap(a: dict, lo: float, hi: float, key: str = "final") -> bool:
    ci = a["ci"] if key == "final" else a["auc_ci"]
    return not (ci[1] < lo or ci[0] > hi)


def gap_closed(auto: float, tuned: float, worst: float) -> float:
    """The share of the worst → tuned difference that the automatic option recovers:
    1 = as good as tuned, 0 = as bad as the worst setting."""
    return (auto - worst) / (tuned - worst)


def vac_study(free: dict, key: str = "final") -> tuple[list, tuple | None, tuple | None]:
    """(sorted [(α_a, stats)] of the finished points by ``key``, worst, median — None for
    an even count) of the α_a study."""
    pts = sorted(((float(a), st) for a, st in (free.get("vac_alpha") or {}).items()
                  if st is not None and key in st), key=lambda p: p[1][key])  # fmt: skip
    if not pts:
        return [], None, None
    return pts, pts[0], pts[(len(pts) - 1) // 2] if len(pts) % 2 else None


def _study_txt(free: dict, key: str) -> str:
    pts, worst, med = vac_study(free, key)
    if not pts:
        return "α_a study not run"
    txt = f"worst α_a = {worst[0]:g}: {_fmt(worst[1], key)}; "
    if med is not None:
        txt += f"median α_a = {med[0]:g}: {_fmt(med[1], key)}"
    else:
        lo, hi = pts[len(pts) // 2 - 1], pts[len(pts) // 2]
        txt += (f"median {(lo[1][key] + hi[1][key]) / 2:.0f} (α_a = {lo[0]:g}: "
                f"{lo[1][key]:.0f}, α_a = {hi[0]:g}: {hi[1][key]:.0f})")  # fmt: skip
    return txt + f" (of {len(pts)} settings)"


def _match_txt(free: dict, key: str) -> str:
    ve, vt = free.get("vac_eig"), free.get("vac_tuned")
    if ve is None or vt is None or key not in ve or key not in vt:
        return "not run"
    ci = vt["ci"] if key == "final" else vt["auc_ci"]
    txt = "yes" if _overlap(ve, *ci, key=key) else "no"
    _, worst, med = vac_study(free, key)
    if med is not None:
        mci = med[1]["ci"] if key == "final" else med[1]["auc_ci"]
        rel = "tied with" if _overlap(ve, *mci, key=key) else (
            "above" if ve[key] > med[1][key] else "below")  # fmt: skip
        txt += f"; {rel} the median setting (α_a = {med[0]:g}, CIs)"
    if worst is not None and vt[key] != worst[1][key]:
        g = gap_closed(ve[key], vt[key], worst[1][key])
        txt += (
            "; below the worst setting"
            if g < 0
            else f"; gap closed {g:.0%}" + (" (better than tuned)" if g > 1 else "")
        )
    return txt


def vac_row(free: dict) -> str:
    """The eigenvalue-step row: final return and, below it, the mean over all trials."""
    ve, vt = free.get("vac_eig"), free.get("vac_tuned")
    name = "`vac-lstd --set actor_step=eig hessian=h2` (F2, F7)"
    if ve is None:
        return f"| {name} | not run | | | {_study_txt(free, 'final')} | |"
    tuned = "not run" if vt is None else f"α_a = 0.3: {_fmt(vt)}, {vt['reps']} reps"
    row = (f"| {name} | {ve['reps']} × {ve['trials']} | {_fmt(ve)} | {tuned} | "
           f"{_study_txt(free, 'final')} | {_match_txt(free, 'final')} |")  # fmt: skip
    if "auc" in ve:
        tuned_a = "not run" if vt is None else f"α_a = 0.3: {_fmt(vt, 'auc')}"
        row += (f"\n| the same, mean return over all {ve['trials']} trials (learning speed "
                f"and final together) | {ve['reps']} × {ve['trials']} | {_fmt(ve, 'auc')} | "
                f"{tuned_a} | {_study_txt(free, 'auc')} | {_match_txt(free, 'auc')} |")  # fmt: skip
    return row


def vac_study_section(free: dict) -> list[str]:
    pts, worst, med = vac_study(free)
    ve = free.get("vac_eig")
    if not pts:
        return []
    lines = [
        "",
        "## The VAC α_a study beside the eigenvalue step",
        "",
        "`vac-lstd` with its tuned parameters (η_F = 0.9, λ = 0.6, η_c = 0.99, A₀ = 10⁻³I, "
        "ε_angle = 1°) and α_a varied; the thesis prints no α_a sweep (Figures 4-5/4-6 vary "
        "η_F with α_a retuned per η_F to 0.1, 0.2 or 0.3, Table 4-3), so the study is "
        "Table 4-3's α_a values widened by one point each way (THESIS-AC §3.8 item 8). "
        "`actor_step=eig hessian=h2` steps g/|λ_absmax(H₂)| with H₂ from the critic's V "
        "shifted by −V_min (`lrsel/agents/second_order.py`), no α_a. The tags below mark "
        "worst and median by final return; the option table's second VAC row ranks by the "
        "mean over all trials.",
        "",
        "| setting | reps × trials | final return (95 % CI) | per repetition | mean return "
        "over all trials (95 % CI) | 90 % after | success |",
        "|---|---|---|---|---|---|---|",
    ]
    for a, st in sorted(pts, key=lambda p: p[0]):
        tag = " (tuned)" if a == 0.3 else ""
        tag += " (worst)" if worst is not None and a == worst[0] else ""
        tag += " (median)" if med is not None and a == med[0] else ""
        lines.append(
            f"| α_a = {a:g}{tag} | {st['reps']} × {st['trials']} | {_fmt(st)} | "
            f"{_per(st)} | {_fmt(st, 'auc') if 'auc' in st else '—'} | {_t90(st)} | "
            f"{_succ(st)} |"
        )
    if ve is not None:
        lines.append(
            f"| actor_step=eig hessian=h2 | {ve['reps']} × {ve['trials']} | {_fmt(ve)} | "
            f"{_per(ve)} | {_fmt(ve, 'auc') if 'auc' in ve else '—'} | {_t90(ve)} | "
            f"{_succ(ve)} |"
        )
    lines += ["", _vac_reading(free, pts)]
    return lines


def _per(st: dict) -> str:
    return ", ".join(f"{x:.0f}" for x in st["per_rep"])


def _vac_reading(free: dict, pts: list) -> str:
    """What the α_a study and the eigenvalue step show, from the numbers above."""
    ve, vt = free.get("vac_eig"), free.get("vac_tuned")
    if ve is None or vt is None:
        return ""

    def n_lost(st):
        return sum(x < -2000 for x in st["per_rep"])

    lost_txt = ", ".join(
        f"α_a = {a:g} in {n_lost(st)} of {st['reps']}" for a, st in pts if n_lost(st)
    )
    clean = sorted(a for a, st in pts if not n_lost(st))
    t90s = [st["t90"] for _, st in pts if st.get("t90") is not None]
    safe = (
        "never lost it"
        if n_lost(ve) == 0
        else f"lost it in {n_lost(ve)} of {ve['reps']} repetitions"
    )
    auc_clean = [st["auc"] for a, st in pts if not n_lost(st) and "auc" in st]
    return (
        f"Reading: every repetition of the eigenvalue step ends between "
        f"{min(ve['per_rep']):.0f} and {max(ve['per_rep']):.0f}, as those of α_a = "
        f"{', '.join(f'{a:g}' for a in clean) or '—'} do; repetitions that end below −2000 "
        f"(the swing-up lost): {lost_txt or 'none'}; the eigenvalue step {safe}. Its cost is "
        f"speed: 90 % of the learning after {_t90(ve)}, against "
        f"{min(t90s):.0f}–{max(t90s):.0f} s over the α_a study ({_t90(vt)} at the tuned "
        f"α_a), and a mean return over all trials of {ve['auc']:.0f}, below that of every "
        f"α_a that never lost the swing-up ({min(auc_clean):.0f} .. {max(auc_clean):.0f})"
        f"{' and' if ve['auc'] < vt['auc'] else ', above'} the tuned α_a's "
        f"{vt['auc']:.0f}. The step g/|λ_absmax(H₂)| is shorter than α_a g: H₂ weights φφᵀ "
        "by the values shifted by −V_min ≈ 4000 (eq. 5-16 with the worst-case r_min), which "
        "makes |λ_absmax| large. With 5 repetitions a single lost swing-up widens a CI to "
        "thousands, so 'matched' rests on overlapping wide intervals where a row has one."
    )


def _t90(st: dict) -> str:
    return "—" if st.get("t90") is None else f"{st['t90']:.0f} s"


def _succ(st: dict) -> str:
    return "—" if st.get("success") is None else f"{st['success']:.0%}"


def write_free_md(free: dict, path: Path, cmd: str, args) -> None:
    qa, ma = free.get("q_auto"), free.get("model_auto")
    t = VGBP_MD["0.5"]
    finals = sorted(v[0] for k, v in VGBP_MD.items())
    lines = [
        "# Learning-parameter-free options: each beside its tuned counterpart",
        "",
        f"Generated by `{cmd}` (runs under `runs/reproduce_hessian/`). Task "
        "`pendulum-swingup`, nominal, 200 trials per repetition; final return = mean of the "
        "last 10 % of trials per repetition, with the 95 % t-CI over repetitions. The tuned "
        "and the A₀-study numbers are our own measurements in `docs/results/vgbp.md` "
        "(`scripts/reproduce_vgbp.py`, seed 0, same protocol); the A₀ study of Figure 7-2 is "
        "vgbp.md's q-study (q ∈ {10⁻³, 10⁻², 0.1, 0.5, 1, 10}, 10 × 200 each, 20 × 200 at "
        "q = 0.5). The sensitivity sweep in `runs/sensitivity/vgbp-lstd` (5 × 60 trials, "
        "normalised score) is a shorter protocol and not used here. The VAC rows (tuned α_a "
        "= 0.3 and the α_a study) are run by this script under `runs/reproduce_hessian/`. "
        "An option *matches* the tuned setting when the CIs overlap; *gap closed* is "
        "(auto − worst)/(tuned − worst) of the final returns: how much of the loss of the "
        "worst setting of the study the option removes without tuning.",
        "",
        "These options are our extensions of the thesis' chapter 9 recommendations; the "
        "thesis did not build them.",
        "",
        "| option (recommendation) | reps × trials | final return (95 % CI) | tuned | worst / "
        "median of the thesis' parameter study | matched the tuned setting? share of the "
        "worst → tuned gap closed |",
        "|---|---|---|---|---|---|",
    ]

    def row(name, s, rec):
        if s is None:
            return f"| {name} ({rec}) | not run | | | | |"
        lo, hi = s["ci"]
        overlap = not (hi < t[1] or lo > t[2])
        worst = VGBP_MD["0.001"]
        med = sorted(VGBP_MD.items(), key=lambda kv: kv[1][0])
        m2, m3 = med[2][1], med[3][1]
        gap = gap_closed(s["final"], t[0], worst[0])
        return (
            f"| {name} ({rec}) | {s['reps']} × 200 | {s['final']:.0f} ({lo:.0f} .. {hi:.0f}) | "
            f"q = 0.5: {t[0]} ({t[1]} .. {t[2]}), {t[3]} reps | worst q = 10⁻³: {worst[0]} "
            f"({worst[1]} .. {worst[2]}), {worst[3]} reps; median of the six settings "
            f"{(finals[2] + finals[3]) / 2:.0f}, between q = {med[2][0]}: {m2[0]} ({m2[1]} .. "
            f"{m2[2]}) and q = {med[3][0]}: {m3[0]} ({m3[1]} .. {m3[2]}), {m2[3]} reps each | "
            f"{'yes' if overlap else 'no'}; gap closed {gap:.0%} |"
        )

    lines.append(row("`vgbp-lstd --set q=auto`", qa, "F3, 9-2 (3)"))
    if ma is None:
        lines.append("| `vgbp-lstd --set model_k=auto model_scaling=auto` (F4) | not run | | | | |")
    else:
        lo, hi = ma["ci"]
        overlap = not (hi < t[1] or lo > t[2])
        lines.append(
            f"| `vgbp-lstd --set model_k=auto model_scaling=auto` (F4, 9-2 (4)) | {ma['reps']} "
            f"× 200 | {ma['final']:.0f} ({lo:.0f} .. {hi:.0f}) | K = 30, W = [1, 0.1, 1]: "
            f"{t[0]} ({t[1]} .. {t[2]}) | the thesis has no K/W study (our sensitivity sweep, "
            "`docs/results/sensitivity.md`, 5 × 60 trials: K ∈ {10, 20, 30, 50} loses at most "
            "0.054 of normalised score, W's velocity scale 0.005) | "
            f"{'yes' if overlap else 'no'} |"
        )
    if free.get("vac"):
        lines.append(vac_row(free))
    else:
        lines.append(
            "| `vac-lstd --set actor_step=eig hessian=h2` (F2, F7) | pending: `vac-lstd` is not "
            "registered on this branch (or not yet wired to `lrsel.agents.second_order`); the "
            "script runs it and tuned VAC once it is | | | | |"
        )
    lines += [
        "",
        "Learning speed and success (90 % of the learning done after … s of interaction; "
        "success = |θ| < 0.1 rad over the last 0.5 s, final 10 % of trials):",
        "",
        "| run | 90 % after | success |",
        "|---|---|---|",
        "| q = 0.5, K = 30, W = [1, 0.1, 1] (tuned, vgbp.md) | 45 s | 23 % |",
        "| q = 10⁻³ (vgbp.md) | 6 s (nothing learned) | 0 % |",
    ]
    for name, st in (("q=auto", qa), ("model_k=auto model_scaling=auto", ma),
                     ("vac-lstd α_a = 0.3 (tuned)", free.get("vac_tuned")),
                     ("vac-lstd actor_step=eig hessian=h2", free.get("vac_eig"))):  # fmt: skip
        if st is not None and st.get("t90") is not None:
            lines.append(f"| {name} | {st['t90']:.0f} s | {st['success']:.0%} |")
    lines += vac_study_section(free)
    lines += ["", "## q=auto: what it did", ""]
    hist = free.get("q_auto_history") or []
    if qa is not None:
        lines.append(
            "Start q = 10⁻³ (which alone overfits: final −3529, no swing-up); after every "
            "trial the weights are checked against [lowest observed return rate, r_max/(1−γ)] "
            "with a 1 % pad, and on a violation A₀ grows ×10 keeping the LSTD statistics "
            "(`lrsel/critics/overfit.py`). Per repetition: final return, then the restarts "
            "(trial → new q, the reason)."
        )
        lines.append("")
        for r, fin in enumerate(qa["per_rep"]):
            h = hist[r] if r < len(hist) else []
            steps = "; ".join(f"trial {a}: q → {b:g} ({c})" for a, b, c in h) or "none"
            lines.append(f"- rep {r}: final {fin:.0f}; {steps}")
    if ma is not None:
        lines += ["", "## model_k=auto, model_scaling=auto: what it chose", ""]
        for r, fin in enumerate(ma["per_rep"]):
            sel = (free.get("model_history") or [[]] * (r + 1))[r] if free.get(
                "model_history") else []  # fmt: skip
            last = sel[-1] if sel else None
            what = f"K = {last[1]}, W = {[round(x, 3) for x in last[2]]}" if last else "n/a"
            lines.append(f"- rep {r}: final {fin:.0f}; at the end {what}")
    lines += [
        "",
        f"Repetitions used: q=auto {args.auto_reps} × 200 trials, model auto "
        f"{args.model_reps} × 200 trials, VAC (each α_a and actor_step=eig) "
        f"{args.vac_reps} × {args.vac_trials} trials (seed 0, repetitions 0 … n−1; the "
        "counts actually finished are in each row), a budget chosen for "
        "the shared 2-core machine: fewer repetitions than the tuned baseline's 20, so the "
        "CIs are wider and a 'yes' means only that the difference is not resolved at this "
        "count.",
    ]
    atomic_write_text(path, "\n".join(lines) + "\n")
