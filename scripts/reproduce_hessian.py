"""Chapter 5's policy Hessians and the learning-parameter-free options of issue 17.

Writes docs/results/hessian.md (claims C5.1-C5.9 and F6) and docs/results/parameter-free.md
(q=auto, model_k=auto / model_scaling=auto, and the VAC eigenvalue step once ``vac-lstd``
exists). Every measurement is continuable: a finished one is stored as JSON (or as a run
folder with summary.json) under --out and not run again.

    python scripts/reproduce_hessian.py [--out runs/reproduce_hessian] [--auto-reps 4]
        [--model-reps 2] [--hmdp-trials 500] [--h2-trials 50] [--bfgs-reps 100]
        [--asp-seeds 3] [--asp-chi-seeds 1] [--vac-reps 5] [--vac-trials 200]
        [--alphas 0.05,0.1,0.2,0.3,0.5] [--only hessian|free] [--report-only]

The defaults are the counts behind the committed documents.

Measured:
  * ASP on the n = 5 quadratic (C5.8), plain and with Spall's feedback, 50 seeds;
  * the scalar LQ problem of F6 (HMDP, Gauss-Newton, H2 against closed forms; BFGS);
  * at a fixed Gaussian policy (10x10 RBFs) at ϑ = 0 and at ϑ* (a VAC-learned policy):
    HMDP (C5.1-C5.3), H2 (C5.5), one-trial LSTD-Q gradient spreads (C4.17), ASP with
    LSTD-Q gradients over seeds and χ (C5.9);
  * Table 5-2 (C5.6, C5.7): BFGS along one-trial vac-lstd and nac-lstd runs from 0 and ϑ*;
  * vgbp-lstd with q=auto and with model_k=auto model_scaling=auto, 200 trials;
  * vac-lstd over the α_a study and with actor_step=eig hessian=h2.
Parts needing ``vac-lstd`` are reported as pending when it is not registered.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from lrsel.agents import agent_class
from lrsel.agents.base import Agent
from lrsel.agents.registry import AGENTS, _load_all, register
from lrsel.analysis import mean_ci, read_repetitions
from lrsel.critics import LstdQCritic
from lrsel.experiment import RunConfig, run_experiment, run_repetition
from lrsel.features import RbfGrid
from lrsel.hessians import H2, Asp, Bfgs, GaussNewton, Hmdp, eigen_summary
from lrsel.policies import GaussianPolicy
from lrsel.records import write_json
from lrsel.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PEND = "pendulum-swingup"
CMD = "python scripts/reproduce_hessian.py"
REPORT_ONLY = False
# The VAC α_a study: Table 4-3's tuned α_a (0.1, 0.2, 0.3, chosen per η_F) widened by one
# point each way (THESIS-AC §3.8 item 8); the thesis prints no α_a sweep itself.
ALPHAS = (0.05, 0.1, 0.2, 0.3, 0.5)


def stored(path: Path, compute):
    """The JSON at ``path``, computed (and written atomically) if absent."""
    if path.is_file():
        return json.loads(path.read_text())
    print(f"== {path.stem}", flush=True)
    data = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, data, indent=1)  # strict JSON: null for NaN/inf
    return data


# -- statistics ------------------------------------------------------------------------
def angle_spread(G: np.ndarray) -> dict:
    """M8: std of the angles (deg) of each estimate to the mean direction, and of all
    pairwise angles."""
    U = G / np.linalg.norm(G, axis=1, keepdims=True)
    mean = U.mean(0)
    mean /= np.linalg.norm(mean)
    to_mean = np.degrees(np.arccos(np.clip(U @ mean, -1, 1)))
    C = np.clip(U @ U.T, -1, 1)
    iu = np.triu_indices(len(G), 1)
    pair = np.degrees(np.arccos(C[iu]))
    return {"to_mean_std_deg": float(to_mean.std(ddof=1)), "pairwise_std_deg": float(pair.std()),
            "to_mean_mean_deg": float(to_mean.mean()),
            "norm_mean": float(np.linalg.norm(G, axis=1).mean()),
            "norm_std": float(np.linalg.norm(G, axis=1).std(ddof=1))}  # fmt: skip


def eig_stats(Hs: np.ndarray) -> dict:
    """M9 over estimates ``(N, n, n)``."""
    s = eigen_summary(Hs)
    out = {}
    for k in ("lam_max", "lam_absmax", "lam_min", "abs_min"):
        out[k] = [float(np.mean(s[k])), float(np.std(s[k], ddof=1))]
    out["negative_definite"] = float(np.mean(s["negative_definite"]))
    out["cond_median"] = float(np.median(s["cond"]))
    out["n"] = int(len(Hs))
    return out


# -- C5.8: ASP on the n = 5 quadratic ---------------------------------------------------
def asp_quadratic(seeds: int = 50) -> dict:
    its = (25, 50, 100, 200, 400)
    out = {}
    for feedback in (False, True):
        errs = {k: [] for k in its}
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            est = Asp(5, 0.1, feedback=feedback)
            x = rng.normal(size=5)
            for k in range(1, its[-1] + 1):
                G = est.perturbation(rng)
                dG = (x + 0.1 * G + 0.1 * rng.standard_normal(5)) - (
                    x - 0.1 * G + 0.1 * rng.standard_normal(5))  # fmt: skip
                est.update(dG, G)
                if k in errs:
                    errs[k].append(float(np.abs(np.linalg.eigvalsh(est.hessian()) - 1).max()))
        out["feedback" if feedback else "plain"] = {
            str(k): [float(np.median(v)), float(np.percentile(v, 25)), float(np.percentile(v, 75))]
            for k, v in errs.items()
        }  # fmt: skip
    out["seeds"] = seeds
    return out


# -- F6: the scalar LQ problem -----------------------------------------------------------
def lq_problem() -> dict:
    sys.path.insert(0, str(ROOT / "tests"))
    import test_hessians as lq  # the closed forms live with the tests

    g_true, H_true = lq.fd_gradient_hessian(lq.THETA)
    h2_true = lq.finite_horizon_h2(lq.THETA) / lq.K
    rows = []
    for n in (1_000, 10_000, 100_000):
        hm = Hmdp(2, 1.0, batch=n)
        h2 = H2(2, clip_negative=False, batch=n)
        lq.simulate(n, seed=n, hmdp=hm, h2=h2)
        gn = GaussNewton(2)
        for g in hm.gradient():
            gn.observe(g)

        def rel(a, b):
            return float(np.linalg.norm(a - b) / np.linalg.norm(b))

        rows.append({
            "trajectories": n,
            "hmdp": rel(hm.hessian().mean(0), H_true / lq.K),
            "h2": rel(h2.hessian().mean(0), h2_true),
            "gauss_newton": rel(gn.hessian(), np.outer(g_true, g_true) / lq.K**2),
            "hmdp_eigs": np.linalg.eigvalsh(hm.hessian().mean(0)).tolist(),
        })  # fmt: skip
    return {"true_eigs": np.linalg.eigvalsh(H_true / lq.K).tolist(),
            "h2_eigs": np.linalg.eigvalsh(h2_true).tolist(), "rows": rows, "K": lq.K}  # fmt: skip


# -- fixed Gaussian policies on the pendulum --------------------------------------------
class FixedGaussian(Agent):
    """A Gaussian policy that does not learn; records ψ, φ and r of every step."""

    def __init__(self, task, policy: GaussianPolicy, rng, offset: float = 0.0) -> None:
        super().__init__(task, {}, rng)
        self.policy, self.offset = policy, offset
        self.trials: list[dict] = []

    def begin_trial(self, s0):
        self.psi, self.phi, self.r = [], [], []

    def act(self, s):
        phi = self.policy.phi(s)
        mu = self.policy.mean_from(phi)
        a = self.policy.sample_from(phi, self.rng)
        self.phi.append(phi)
        self.psi.append(self.policy.score_from(phi, a, mu))
        self.last_greedy_action = mu
        return a

    def observe(self, s, a, r, s_next, terminal):
        self.r.append(r + self.offset)

    def end_trial(self):
        self.trials.append({"psi": np.array(self.psi), "phi": np.array(self.phi),
                            "r": np.array(self.r)})  # fmt: skip


class FixedGaussianLstdq(FixedGaussian):
    """The thesis' "NonUpdateVAC": a fixed Gaussian policy whose gradient VAC's critic
    learns within each trial (LSTD-Q(λ) over [φ_c; ψ], λ = 0.6, A₀ = 10⁻³I, per step; F =
    Φ/N, eqs 4-5 … 4-8 with no forgetting). Per trial it keeps w (natural gradient), F w
    (vanilla) and, with ``h2=True``, H₂ from the critic's V (5-17, 5-18). The critic is
    restarted at every trial (one trial = one estimate, as in 4-3 and 5-1-3)."""

    def __init__(self, task, policy, rng, offset: float = 0.0, h2: bool = False) -> None:
        super().__init__(task, policy, rng, offset)
        self.h2 = h2
        self.estimates: list[dict] = []

    def begin_trial(self, s0):
        super().begin_trial(s0)
        n = self.policy.n_params
        self.critic = LstdQCritic(self.policy.features, n, gamma=0.97, lam=0.6, q=1e-3,
                                  cond_warn=None)  # fmt: skip
        self.Phi = np.zeros((n, n))
        self.H2 = H2(n)

    def observe(self, s, a, r, s_next, terminal):
        super().observe(s, a, r, s_next, terminal)
        phi, psi = self.phi[-1], self.psi[-1]
        self.critic.observe(s, r + self.offset, s_next, terminal, psi=psi)
        self.Phi += np.outer(phi, phi)  # σ = 1
        if self.h2:
            self.H2.observe(-np.outer(phi, phi), float(self.critic.theta @ phi))

    def end_trial(self):
        w = self.critic.w.copy()
        F = self.Phi / len(self.r)
        est = {"w": w, "Fw": F @ w}
        if self.h2:
            est["H2"] = self.H2.hessian()
        self.estimates.append(est)


def gradient_estimates(theta, trials: int, seed: int, offset=0.0, h2=False) -> list[dict]:
    spec = load_spec(PEND)
    agent = FixedGaussianLstdq(spec, pendulum_policy(theta), np.random.default_rng(seed),
                               offset, h2)  # fmt: skip
    _register_fixed()
    run_repetition(RunConfig(PEND, "fixed-gaussian-lstdq", {}, trials=trials, seed=seed), 0,
                   agent=agent)  # fmt: skip
    return agent.estimates


def vac_gradients(trials: int, theta=0.0) -> dict:
    """C4.17 / C5.4: the spread of one-trial natural (w) and vanilla (F w) gradients."""
    est = gradient_estimates(theta, trials, seed=47)
    return {
        "natural": angle_spread(np.array([e["w"] for e in est])),
        "vanilla": angle_spread(np.array([e["Fw"] for e in est])),
        "trials": trials,
    }


def h2_critic(trials: int, theta=0.0) -> dict:
    """C5.5 as in 5-1-3: rewards + 150, Ṽ = max(V, 0) of VAC's critic, one trial each."""
    est = gradient_estimates(theta, trials, seed=56, offset=150.0, h2=True)
    Hs = np.array([e["H2"] for e in est])
    stats = eig_stats(Hs)
    absmax = eigen_summary(Hs)["lam_absmax"]
    stats["eig_step"] = [float(np.mean(1 / np.abs(absmax))), float(np.std(1 / np.abs(absmax)))]
    stats["trials"] = trials
    return stats


def asp_pendulum(iterations: int, chi: float = 0.1, theta=0.0, seed: int = 0) -> dict:
    """C5.9 at ϑ: each ASP iteration runs one trial at ϑ + χΓ and one at ϑ − χΓ, each with
    a fresh critic, and uses the difference of their vanilla gradients (F w). ``seed`` 0 is
    the first measurement's stream; seed s > 0 draws Γ and the trials from other seeds."""
    n = 100
    base = np.zeros(n) + theta
    rng = np.random.default_rng(59 if seed == 0 else (59, seed))
    off = 10_000 + 1_000_000 * seed
    est = Asp(n, chi)
    changes, snapshots = [], []
    for i in range(1, iterations + 1):
        G = est.perturbation(rng)
        plus = gradient_estimates(base + chi * G, 1, seed=off + 2 * i)[0]["Fw"]
        minus = gradient_estimates(base - chi * G, 1, seed=off + 1 + 2 * i)[0]["Fw"]
        est.update(plus - minus, G)
        snapshots.append(est.hessian().copy())
        if i > 20:
            H, old = snapshots[-1], snapshots[-21]
            changes.append(float(np.linalg.norm(H - old) / np.linalg.norm(H)))
    converged = next((i + 21 for i, c in enumerate(changes) if c < 0.05), None)
    return {"eig": eig_stats(est.hessian()[None]), "iterations": iterations, "chi": chi,
            "first_change_below_5pct": converged, "seed": seed,
            "change_at_end": changes[-1] if changes else None,
            "change_at": {str(k): changes[k - 21] for k in (50, 100, 200, 400)
                          if 21 <= k <= iterations},
            "eigs": np.linalg.eigvalsh(est.hessian()).tolist()}  # fmt: skip


def asp_seeds(out: Path, label: str, theta, seeds: int, iterations: int, chi: float = 0.1):
    """C5.9 over seeds at one ϑ: one JSON per seed (seed 0 at ϑ = 0 is the file of the first
    measurement), and the spread over seeds of λ_max, λ_min, λ_absmax and the change."""
    runs = []
    for sd in range(seeds):
        tag = "" if label == "zero" else f"_{label}"
        chi_tag = "" if chi == 0.1 else f"_chi{chi:g}"
        name = f"asp_pendulum{tag}_{iterations}{chi_tag}" + (f"_seed{sd}" if sd else "")
        path = out / f"{name}.json"
        if REPORT_ONLY and not path.is_file():
            continue
        runs.append(stored(path, lambda s=sd: asp_pendulum(iterations, chi, theta, s)))
    if not runs:
        return None

    def spread(vals):
        v = np.asarray([np.nan if x is None else x for x in vals], float)
        if not np.isfinite(v).all():
            return [None, None]
        return [float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0]

    lmax = [r["eig"]["lam_max"][0] for r in runs]
    lmin = [r["eig"]["lam_min"][0] for r in runs]
    labs = [r["eig"]["lam_absmax"][0] for r in runs]
    return {"seeds": len(runs), "iterations": iterations, "chi": chi,
            "lam_max": spread(lmax), "lam_min": spread(lmin), "lam_absmax": spread(labs),
            "negative_definite": float(np.mean([m < 0 for m in lmax])),
            "change_at_end": spread([r["change_at_end"] for r in runs]),
            "converged": [r["first_change_below_5pct"] for r in runs],
            "change_at": {k: spread([r.get("change_at", {}).get(k) for r in runs])
                          for k in ("50", "100", "200")}}  # fmt: skip


def _register_fixed() -> None:
    """Register the script's fixed-policy agents (the experiment loop looks agents up by
    name); only inside this process."""
    _load_all()
    for name, cls in (("fixed-gaussian", FixedGaussian), ("fixed-gaussian-lstdq",
                                                          FixedGaussianLstdq)):  # fmt: skip
        if name not in AGENTS:
            register(name, tags=("baseline",))(cls)


def pendulum_policy(theta) -> GaussianPolicy:
    f = RbfGrid([-math.pi, -25.0], [math.pi, 25.0], [10, 10])  # Table 4-2
    return GaussianPolicy(f, 1, 1.0, theta0=theta)


def rollouts(trials: int, seed: int, theta=0.0, offset: float = 0.0) -> list[dict]:
    spec = load_spec(PEND)
    agent = FixedGaussian(spec, pendulum_policy(theta), np.random.default_rng(seed), offset)
    _register_fixed()
    config = RunConfig(PEND, "fixed-gaussian", {}, trials=trials, seed=seed)
    run_repetition(config, 0, agent=agent)
    return agent.trials


def hmdp_pendulum(trials: int, theta=0.0) -> dict:
    """C5.1-C5.3 at ϑ (0 or ϑ*): one HMDP estimate per 100-step trial, γ = 0.97."""
    data = rollouts(trials, seed=51, theta=theta)
    out = {}
    for form, new_term in (("printed", True), ("kakade", False)):
        Hs, Gs = [], []
        for t in data:
            est = Hmdp(100, 0.97, discount_new_term=new_term)
            for psi, phi, r in zip(t["psi"], t["phi"], t["r"], strict=True):
                est.observe(psi, -np.outer(phi, phi), r)  # ∂²ln π = −φφᵀ/σ², σ = 1
            Hs.append(est.hessian())
            Gs.append(est.gradient())
        out[form] = {"eig": eig_stats(np.array(Hs)), "grad": angle_spread(np.array(Gs))}
    out["trials"] = trials
    out["steps"] = int(len(data[0]["r"]))
    return out


def h2_pendulum(trials: int, theta=0.0) -> dict:
    """C5.5 at ϑ = 0 with rewards + 150 (5-16): H2 = (1/k) Σ Ṽ ∂²ln π (5-17, 5-18), Ṽ the
    rescaled Monte-Carlo return of the shifted rewards (no critic on main)."""
    data = rollouts(trials, seed=55, theta=theta, offset=150.0)
    gam = 0.97
    Hs, rmin = [], np.inf
    for t in data:
        r = t["r"]
        rmin = min(rmin, r.min())
        T = r.size
        g = gam ** np.arange(T)
        G = np.cumsum((r * g)[::-1])[::-1] / g
        V = G / (1 - gam ** (T - np.arange(T)))
        est = H2(100)
        for phi, v in zip(t["phi"], V, strict=True):
            est.observe(-np.outer(phi, phi), v)
        Hs.append(est.hessian())
    stats = eig_stats(np.array(Hs))
    absmax = eigen_summary(np.array(Hs))["lam_absmax"]
    stats["eig_step"] = [float(np.mean(1 / np.abs(absmax))), float(np.std(1 / np.abs(absmax)))]
    stats["min_shifted_reward"] = float(rmin)
    stats["steps"] = int(len(data[0]["r"]))
    stats["trials"] = trials
    return stats


def bfgs_noise() -> dict:
    """BFGS with exact gradients recovers a quadratic's Hessian; with noisy gradients and
    small steps (as in 5-2-1) it does not settle (C5.7 mechanism), on the n = 5 quadratic."""
    rng = np.random.default_rng(7)
    out = {}
    for noise in (0.0, 0.01, 0.1):
        est = Bfgs(5, h0=1.0)
        x = rng.normal(size=5)
        for _ in range(50):
            est.observe(x, x + noise * rng.standard_normal(5))
            x = x - 0.05 * (x + noise * rng.standard_normal(5))
        lam = np.linalg.eigvalsh(est.hessian())
        ch = est.changes
        out[str(noise)] = {
            "eigs": lam.tolist(), "first10_change": float(np.mean(ch[:10])),
            "last10_change": float(np.mean(ch[-10:])), "updates": est.updates,
        }  # fmt: skip
    return out


# -- Table 5-2 (C5.6, C5.7): BFGS along VAC's and NAC's own actor updates ----------------
def stored_reps(path: Path, reps: int, compute_one) -> list:
    """Per-repetition results in one JSON list at ``path``: the missing ones up to ``reps``
    are computed in order and the file is rewritten after each (a rerun continues)."""
    done = json.loads(path.read_text()) if path.is_file() else []
    if len(done) < reps and not REPORT_ONLY:
        print(f"== {path.stem}: {len(done)} -> {reps}", flush=True)
        path.parent.mkdir(parents=True, exist_ok=True)
        for r in range(len(done), reps):
            done.append(compute_one(r))
            write_json(path, done, indent=None)
    return done[:reps]


def bfgs_trial(agent: str, theta0: np.ndarray, rep: int) -> dict:
    """One trial of ``agent`` (tuned parameters, ``actor_step=fixed``) from ϑ₀ with its
    gradient log; BFGS (5-19, 5-20) along its actor updates from H₀ = I (as printed) and
    from H₀ = −I (THESIS-AC §4.5's variant)."""
    from lrsel.bfgs_along import bfgs_along, update_path
    from lrsel.experiment import new_agent

    spec = load_spec(PEND)
    params = agent_class(agent).resolve_params(spec, {"record_gradients": True})
    config = RunConfig(PEND, agent, params, trials=1, seed=52)
    ag = new_agent(config, rep)
    ag.policy.params = theta0
    rows = run_repetition(config, rep, agent=ag)
    thetas, J, _ = update_path(ag.gradients.arrays(), theta0, ag.step_kind, params["alpha_a"])
    out = {"updates": int(len(J)), "return": float(rows[0][1])}
    for h0 in (1.0, -1.0):
        est = bfgs_along(thetas, J, h0)
        key = "plus" if h0 > 0 else "minus"
        out[key] = {"eigs": np.linalg.eigvalsh(est.hessian()).tolist(),
                    "changes": est.changes, "skipped": est.skipped}  # fmt: skip
    return out


def bfgs_summary(reps: list[dict]) -> dict:
    """Table 5-2's statistics over the repetitions, per H₀, and C5.7's convergence test on
    the relative changes c_k = ‖H̃_{k+1} − H̃_k‖/‖H̃_k‖ of each trial, without the first
    update (the one that replaces H₀, whose influence one trial is meant to remove, 5-2-1):
    the mean c over the second half of the updates over that of the first half (THESIS-AC
    C5.7: "does not decay" if ≥ 0.5), and the mean c over the last quarter (settled if
    < 5 %, the criterion used for ASP)."""
    from lrsel.bfgs_along import table_5_2

    n = len(reps[0]["plus"]["eigs"])
    ups = [r["updates"] for r in reps]
    out = {"reps": len(reps), "updates": [float(np.mean(ups)), int(min(ups)), int(max(ups))],
           "share_2k_below_n": float(np.mean([2 * k < n for k in ups]))}  # fmt: skip
    for key in ("plus", "minus"):
        t = table_5_2([r[key]["eigs"] for r in reps])
        ratios, last = [], []
        for r in reps:
            ch = np.asarray(r[key]["changes"], float)[1:]
            if ch.size >= 4:
                h = ch.size // 2
                ratios.append(float(ch[h:].mean() / ch[:h].mean()))
                last.append(float(ch[-max(1, ch.size // 4) :].mean()))
        t["change_ratio_median"] = float(np.median(ratios)) if ratios else None
        t["settles"] = float(np.mean(np.array(ratios) < 0.5)) if ratios else None
        t["last_quarter_change_median"] = float(np.median(last)) if last else None
        t["last_quarter_below_5pct"] = float(np.mean(np.array(last) < 0.05)) if last else None
        t["norm_median"] = float(np.median([np.linalg.norm(r[key]["eigs"]) for r in reps]))
        out[key] = t
    return out


def bfgs_pendulum(out: Path, reps: int, theta_star) -> dict:
    """Table 5-2: per gradient (VAC: F w; NAC: w) and ϑ₀ ∈ {ϑ*, 0}, ``reps`` one-trial runs."""
    res = {}
    for agent, grad in (("vac-lstd", "vanilla"), ("nac-lstd", "natural")):
        for label, theta0 in (("star", theta_star), ("zero", np.zeros(100))):
            if theta0 is None:
                continue
            data = stored_reps(out / f"bfgs_{agent}_{label}.json", reps,
                               lambda r, a=agent, t=theta0: bfgs_trial(a, t, r))  # fmt: skip
            if data:
                res[f"{grad}_{label}"] = bfgs_summary(data)
    return res


# -- parameter-free studies -------------------------------------------------------------
def study(
    root: Path, name: str, agent: str, overrides: dict, reps: int, trials: int = 200,
    save_agents: bool = False,
):  # fmt: skip
    out = root / name
    summary = out / "summary.json"
    if summary.is_file():
        data = json.loads(summary.read_text())
        if data["reps"] == reps and data["trials"] == trials:
            return data
    if REPORT_ONLY:
        return None
    spec = load_spec(PEND)
    params = agent_class(agent).resolve_params(spec, overrides)
    config = RunConfig(PEND, agent, params, "nominal", trials, reps, 0)
    print(f"== {name}: {reps} x {trials} trials", flush=True)
    return run_experiment(config, out, workers=1, progress=True, save_agents=save_agents)


def tail_stats(run_dir: Path) -> dict | None:
    if not any(run_dir.glob("rep-*.csv")):
        return None
    reps = read_repetitions(run_dir)
    ret = reps["return"]
    tail = max(1, int(round(0.1 * ret.shape[1])))
    per = ret[:, -tail:].mean(1)
    mean, lo, hi = mean_ci(per[:, None])
    whole = ret.mean(1)  # the mean return over all trials: the area under the curve
    am, alo, ahi = mean_ci(whole[:, None])
    out = {"final": float(mean[0]), "ci": [float(lo[0]), float(hi[0])],
           "reps": int(ret.shape[0]), "trials": int(ret.shape[1]),
           "auc": float(am[0]), "auc_ci": [float(alo[0]), float(ahi[0])],
           "per_rep": per.tolist()}  # fmt: skip
    if (run_dir / "summary.json").is_file():
        summary = json.loads((run_dir / "summary.json").read_text())
        out["t90"] = summary.get("interaction_s_to_90pct")
        out["success"] = summary.get("final_success_rate")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "reproduce_hessian")
    ap.add_argument("--auto-reps", type=int, default=4)
    ap.add_argument("--model-reps", type=int, default=2)
    ap.add_argument("--hmdp-trials", type=int, default=500)
    ap.add_argument("--h2-trials", type=int, default=50)
    ap.add_argument("--grad-trials", type=int, default=100)
    ap.add_argument("--asp-iterations", type=int, default=200)
    ap.add_argument(
        "--asp-seeds",
        type=int,
        default=3,
        help="ASP on the pendulum: seeds at ϑ* and at ϑ = 0 (0: skip)",
    )
    ap.add_argument(
        "--asp-chi-seeds",
        type=int,
        default=1,
        help="ASP at ϑ* with χ = 0.03 and 0.3: seeds each (0: skip)",
    )
    ap.add_argument(
        "--bfgs-reps",
        type=int,
        default=100,
        help="Table 5-2: one-trial VAC/NAC runs per ϑ₀ (thesis: 100)",
    )
    ap.add_argument(
        "--vac-reps",
        type=int,
        default=5,
        help="VAC α_a study and actor_step=eig: repetitions per setting",
    )
    ap.add_argument("--vac-trials", type=int, default=200)
    ap.add_argument(
        "--alphas",
        type=lambda t: [float(x) for x in t.split(",")],
        default=list(ALPHAS),
        help="the VAC α_a study, comma-separated",
    )
    ap.add_argument("--only", choices=("hessian", "free"), default=None)
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing new; report the repetitions already finished")  # fmt: skip
    args = ap.parse_args(argv)
    global REPORT_ONLY
    REPORT_ONLY = args.report_only
    out = args.out
    res: dict = {}
    if args.only != "free":
        res["asp"] = stored(out / "asp_quadratic.json", asp_quadratic)
        res["lq"] = stored(out / "lq.json", lq_problem)
        res["bfgs"] = stored(out / "bfgs_quadratic.json", bfgs_noise)
        res["hmdp"] = stored(out / f"hmdp_pendulum_{args.hmdp_trials}.json",
                             lambda: hmdp_pendulum(args.hmdp_trials))  # fmt: skip
        res["h2"] = stored(out / f"h2_pendulum_{args.h2_trials}.json",
                           lambda: h2_pendulum(args.h2_trials))  # fmt: skip
        res["vac_grad"] = stored(out / f"vac_gradients_{args.grad_trials}.json",
                                 lambda: vac_gradients(args.grad_trials))  # fmt: skip
        res["h2_critic"] = stored(out / f"h2_critic_{args.h2_trials}.json",
                                  lambda: h2_critic(args.h2_trials))  # fmt: skip
        res["asp_pend"] = stored(out / f"asp_pendulum_{args.asp_iterations}.json",
                                 lambda: asp_pendulum(args.asp_iterations))  # fmt: skip
        theta_star = vac_theta_star(out)
        if theta_star is not None:
            summary = json.loads((out / "vac-lstd_theta-star" / "summary.json").read_text())
            res["theta_star_return"] = summary["final_return"]
            n_h, n_2 = args.hmdp_trials, args.h2_trials
            res["hmdp_star"] = stored(
                out / f"hmdp_pendulum_star_{n_h}.json", lambda: hmdp_pendulum(n_h, theta_star)
            )
            res["h2_star"] = stored(
                out / f"h2_pendulum_star_{n_2}.json", lambda: h2_pendulum(n_2, theta_star)
            )
            res["bfgs_pend"] = bfgs_pendulum(out, args.bfgs_reps, theta_star)
        else:
            res["bfgs_pend"] = bfgs_pendulum(out, args.bfgs_reps, None)
        if args.asp_seeds:  # ϑ* first: the thesis' case
            if theta_star is not None:
                res["asp_star"] = asp_seeds(
                    out, "star", theta_star, args.asp_seeds, args.asp_iterations
                )
            res["asp_zero"] = asp_seeds(out, "zero", 0.0, args.asp_seeds, args.asp_iterations)
        if args.asp_chi_seeds and theta_star is not None:  # C5.9: "χ = 0.1 the best"
            res["asp_chi"] = {
                f"{c:g}": asp_seeds(out, "star", theta_star, args.asp_chi_seeds,
                                    args.asp_iterations, c)
                for c in (0.03, 0.3)
            }  # fmt: skip
        from reproduce_hessian_docs import write_hessian_md

        write_hessian_md(res, ROOT / "docs" / "results" / "hessian.md", CMD)
    if args.only != "hessian":
        free = {}
        study(out, "vgbp-lstd_q-auto", "vgbp-lstd", {"q": "auto"}, args.auto_reps,
              save_agents=True)  # fmt: skip
        free["q_auto"] = tail_stats(out / "vgbp-lstd_q-auto")
        free["q_auto_history"] = q_auto_history(out / "vgbp-lstd_q-auto", args.auto_reps)
        study(out, "vgbp-lstd_model-auto", "vgbp-lstd",
              {"model_k": "auto", "model_scaling": "auto"}, args.model_reps,
              save_agents=True)  # fmt: skip
        free["model_auto"] = tail_stats(out / "vgbp-lstd_model-auto")
        free["model_history"] = model_history(out / "vgbp-lstd_model-auto", args.model_reps)
        _load_all()
        free["vac"] = "vac-lstd" in AGENTS and "actor_step" in agent_class("vac-lstd").params
        if free["vac"]:
            n, T = args.vac_reps, args.vac_trials
            study(out, "vac-lstd_eig-h2", "vac-lstd", {"actor_step": "eig", "hessian": "h2"},
                  n, T)  # fmt: skip
            free["vac_eig"] = tail_stats(out / "vac-lstd_eig-h2")
            free["vac_alpha"] = {}
            for a in args.alphas:
                name = f"vac-lstd_alpha{a:g}"
                study(out, name, "vac-lstd", {"alpha_a": a}, n, T)
                free["vac_alpha"][f"{a:g}"] = tail_stats(out / name)
            free["vac_tuned"] = free["vac_alpha"].get("0.3")
        from reproduce_hessian_docs import write_free_md

        write_free_md(free, ROOT / "docs" / "results" / "parameter-free.md", CMD, args)
    return 0


def vac_theta_star(out: Path):
    """ϑ*: the policy of one ``vac-lstd`` repetition after 200 trials with its tuned
    parameters (the thesis' "optimal policy vector learned with regular VAC"); None while
    ``vac-lstd`` is not registered."""
    _load_all()
    if "vac-lstd" not in AGENTS:
        return None
    study(out, "vac-lstd_theta-star", "vac-lstd", {}, 1, save_agents=True)
    if REPORT_ONLY and not (out / "vac-lstd_theta-star" / "rep-000.agent").is_file():
        return None
    agent = Agent.load(out / "vac-lstd_theta-star" / "rep-000.agent")
    return np.array(agent.policy.params, dtype=float)


def model_history(run_dir: Path, reps: int) -> list:
    """Per repetition, the (samples seen, K, W) of each selection, from the saved agents."""
    out = []
    for r in range(reps):
        path = run_dir / f"rep-{r:03d}.agent"
        out.append(
            [list(h) for h in Agent.load(path).model.selection.history] if path.is_file() else []
        )
    return out


def q_auto_history(run_dir: Path, reps: int) -> list:
    """Per repetition, the (trial, new q, reason) of each A₀ restart, from the saved agents."""
    return [
        [list(h) for h in Agent.load(run_dir / f"rep-{r:03d}.agent").auto_q.history]
        for r in range(reps)
        if (run_dir / f"rep-{r:03d}.agent").is_file()
    ]


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
