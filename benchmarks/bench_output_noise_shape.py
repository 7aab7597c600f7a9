"""What limits the shape of B_out at the paper's campaign size (341 pairs): the marginal KS of
one (N_g, p) fit against the true law, for fit variants that the identification does not use.

    python benchmarks/bench_output_noise_shape.py --seeds 0,1,2                 # fit variants
    python benchmarks/bench_output_noise_shape.py --seeds 0,1,2 --moments true  # Eq 27 oracle
    python benchmarks/bench_output_noise_shape.py --seeds 0,1,2,3,4,5 --floor   # moments alone
    python benchmarks/bench_output_noise_shape.py --law lognormal ...

Variants of the fit (trackuq.output_noise.model.fit, on the identification's own stream):
``base`` the fit itself; ``fresh`` every accepted ascent iterate scored on a fresh germ sample
(drawn independently of the common random numbers the ascent follows, through the same basis
transform: the law ``sample-noise`` draws), the best kept (early stopping against the fit's
overfitting of its own germ sample); ``rounds3`` the polish run three times, each on a new germ
sample, with the same early stopping. ``--moments true`` normalises with the law's own mean and
covariance (Eq 27 from 1,000,000 draws) instead of the pairs'. ``--floor``: no fit; the true
law moved to the pairs' own mean and standard deviation per marginal, which any B_out of
Eqs 21, 27 and 28 shares (its mean and covariance are the pairs').

Laws: ``heavy`` = trackuq.calibration.model_checks.heavy_tailed_law; ``lognormal`` = the
correlated shifted-lognormal law of tests/test_output_noise.py (``skewed_law``, repeated here);
``skewed`` = model_checks.skewed_law, quadratic in a 9-D Gaussian, so inside the family of
(9, 2): there the true law's own [y] (least squares of eta on the fit's basis over fresh draws,
retracted to the manifold) is scored as well (``truth``), on the same fresh germ sample.
KS: two-sample, 100,000 draws of B_out against 1,000,000 of the law (reference seed 987654).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from trackuq.calibration import model_checks
from trackuq.output_noise import model as on
from trackuq.seeds import rng as derived_rng
from trackuq.stats.kde import KDELogLikelihood, silverman_bandwidth
from trackuq.stats.polynomial_chaos import hermite_basis, multi_indices, sampled_basis
from trackuq.stats.stiefel import polar_retraction, random_search, riemannian_ascent


def lognormal_law(n: int, rng: np.random.Generator) -> np.ndarray:
    """The law of tests/test_output_noise.py::skewed_law (equicorrelation 0.3, shifted
    lognormal marginals of exponents 1.0 .. 0.3 of both signs, scales 0.1 .. 0.3)."""
    corr = 0.3 * np.ones((9, 9)) + 0.7 * np.eye(9)
    z = rng.standard_normal((n, 9)) @ np.linalg.cholesky(corr).T
    s = np.array([1.0, 0.9, 0.8, 0.7, 0.6, 0.5, -0.9, -0.7, 0.3])
    scale = np.linspace(0.1, 0.3, 9)
    return scale * (np.exp(s * z) - np.exp(s**2 / 2)) / np.abs(s)


LAWS = {"heavy": model_checks.heavy_tailed_law, "lognormal": lognormal_law,
        "skewed": model_checks.skewed_law}


def fit_fresh(eta, ng, p, s, rng, rounds=1, bandwidth_factor=1.0) -> on.PCEFit:
    """The fit with early stopping on a fresh germ sample (module docstring)."""
    m, alphas = eta.shape[1], multi_indices(ng, p)
    y = np.zeros((m, len(alphas)))
    y[np.arange(m), np.arange(m)] = 1.0

    def stage(n, y, iters, search):
        basis, psi = sampled_basis(rng.standard_normal((n, ng)), alphas)
        lik = KDELogLikelihood(eta, psi, bandwidth=bandwidth_factor * silverman_bandwidth(n, m))
        fresh = basis.apply(hermite_basis(rng.standard_normal((n, ng)), alphas))
        val = KDELogLikelihood(eta, fresh, bandwidth=lik.s)
        best = [y, -np.inf]

        def keep(yy):
            v = val.value(yy)
            if v > best[1]:
                best[:] = [yy.copy(), v]

        if search:
            y, _ = random_search(lik.value, y, rng, s.random_trials, s.local_trials)
        riemannian_ascent(lik.value_and_grad, y, iters, s.rel_tol, monitor=keep)
        return best[0], basis

    y, _ = stage(s.n_samples_search, y, s.max_iter, True)
    for _ in range(rounds):
        y, basis = stage(s.n_samples, y, s.polish_iter, False)
    return on.PCEFit(ng, p, alphas, polar_retraction(y), basis, float("nan"), 0)


def true_fit(f: on.PCEFit, pca: on.PCANormalisation) -> on.PCEFit:
    """The (9, 2) [y] of model_checks.skewed_law itself on the basis of fit f: eta of the law's
    draws regressed on the transformed Hermite basis of the same germs, retracted."""
    xi = np.random.default_rng(4242).standard_normal((200_000, 9))
    z = xi
    x = ((z + model_checks.SKEW_C * (z**2 - 1)) / np.sqrt(1 + 2 * model_checks.SKEW_C**2)
         * model_checks.SKEW_SCALE)
    eta = pca.to_eta(x @ model_checks.MIXING)
    psi = f.basis.apply(hermite_basis(xi, f.alphas))
    y = np.linalg.lstsq(psi.T, eta - eta.mean(axis=0), rcond=None)[0].T
    return on.PCEFit(f.ng, f.p, f.alphas, polar_retraction(y), f.basis, float("nan"), 0)


def fresh_loglik(f: on.PCEFit, eta, n: int) -> float:
    """Eq 29 at the data under the KDE of n fresh draws of the fitted law."""
    return KDELogLikelihood(eta, f.eta_sample(n, np.random.default_rng(99)).T).value(np.eye(9))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--pairs", type=int, default=341)
    ap.add_argument("--law", choices=sorted(LAWS), default="heavy")
    ap.add_argument("--candidate", default="9,2", metavar="NG,P")
    ap.add_argument("--variants", default="base,fresh,rounds3")
    ap.add_argument("--moments", choices=("data", "true"), default="data")
    ap.add_argument("--bandwidth-factor", type=float, default=1.0,
                    help="kernel bandwidth of the fresh variants times this factor")
    ap.add_argument("--floor", action="store_true")
    args = ap.parse_args()
    law = LAWS[args.law]
    reference = law(1_000_000, np.random.default_rng(987654))
    s = on.OutputNoiseSettings.from_config({"replicates": 0})
    ng, p = (int(v) for v in args.candidate.split(","))
    print(f"load average={os.getloadavg()[0]:.1f}, law={args.law}, nu={args.pairs}, "
          f"n_samples={s.n_samples}, (N_g, p)=({ng}, {p}), moments={args.moments}")
    for seed in (int(v) for v in args.seeds.split(",")):
        b = law(args.pairs, np.random.default_rng(seed))
        own = model_checks.marginal_ks(b, reference)
        if args.floor:
            ratio = b.std(axis=0, ddof=1) / reference.std(axis=0)
            moved = (reference[:200_000] - reference.mean(axis=0)) * ratio + b.mean(axis=0)
            ks = model_checks.marginal_ks(moved, reference)
            print(f"seed {seed}: std ratio {' '.join(f'{v:.2f}' for v in ratio)}; KS of the law "
                  f"at the pairs' moments max {ks.max():.3f} | {' '.join(f'{k:.3f}' for k in ks)}"
                  f"; the pairs' own max {own.max():.3f}", flush=True)
            continue
        pca = on.PCANormalisation.from_samples(b if args.moments == "data" else reference)
        eta = pca.to_eta(b)
        for variant in args.variants.split(","):
            rng = derived_rng(s.seed, "output-noise", "tangent", ng, p)
            t = time.process_time()
            if variant == "base":
                f = on.fit(eta, ng, p, s, rng)
            else:
                rounds = int(variant[6:]) if variant.startswith("rounds") else 1
                f = fit_fresh(eta, ng, p, s, rng, rounds, args.bandwidth_factor)
            cpu = time.process_time() - t
            draws = pca.to_b(f.eta_sample(100_000, np.random.default_rng([seed, 2])))
            ks = model_checks.marginal_ks(draws, reference)
            print(f"seed {seed} {variant:8s} {cpu:5.1f} CPU-s, fresh-germ log-likelihood "
                  f"{fresh_loglik(f, eta, s.n_samples):8.1f}; KS max {ks.max():.3f} "
                  f"(b{int(np.argmax(ks)) + 1}) | {' '.join(f'{k:.3f}' for k in ks)}; the pairs' "
                  f"own max {own.max():.3f}", flush=True)
            if args.law == "skewed" and (ng, p) == (9, 2) and variant == "base":
                t = true_fit(f, pca)
                ks = model_checks.marginal_ks(
                    pca.to_b(t.eta_sample(100_000, np.random.default_rng([seed, 2]))), reference)
                print(f"seed {seed} truth    fresh-germ log-likelihood "
                      f"{fresh_loglik(t, eta, s.n_samples):8.1f}; KS max {ks.max():.3f} | "
                      f"{' '.join(f'{k:.3f}' for k in ks)}", flush=True)


if __name__ == "__main__":
    main()
