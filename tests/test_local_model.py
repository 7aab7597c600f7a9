"""Local model: projection (Eq 15), quadratic identity, fast vs naive likelihood (Eqs 12-14),
delta recovery, reproducibility, local realizations (Eqs 16, 34)."""

import json

import numba
import numpy as np
import pytest

from trackuq.errors import DataError
from trackuq.seeds import rng as label_rng
from trackuq.stats.kde import grid_logpdf, logpdf_scipy
from trackuq.track_model.global_model import build_global_model
from trackuq.track_model.local_model import (
    DeltaSettings,
    coarse_grid,
    load_local_samples,
    naive_loglik,
    project,
    quadratic_forms,
    realization_deltas,
    rebuild_track,
    refined_grid,
    sample_abc,
    sample_local,
    save_local_samples,
    search_delta_coarse,
    search_delta_refined,
    w_from_abc,
    w_meas,
)


def fields(n_rec, n_pts, seed, corr=(3.0, 5.0, 2.0, 1.5), mixture=0.3):
    """(n_rec, 4, n_pts) mm: Gaussian-smoothed white noise, lognormal amplitude per record."""
    r = np.random.default_rng(seed)
    s = np.arange(n_pts)
    out = np.empty((n_rec, 4, n_pts))
    for k in range(4):
        kern = np.fft.rfft(np.fft.ifftshift(np.exp(-0.5 * ((s - n_pts // 2) / corr[k]) ** 2)))
        f = np.fft.irfft(np.fft.rfft(r.standard_normal((n_rec, n_pts)), axis=1) * kern, n_pts,
                         axis=1)
        out[:, k] = (k + 1) * 0.5 * f / f.std() * r.lognormal(0, mixture, size=(n_rec, 1))
    return out + 0.2


@pytest.fixture(scope="module")
def gm():
    return build_global_model(fields(300, 80, seed=11), energy_fraction=0.9)


@pytest.fixture(scope="module")
def x0(gm):
    return fields(1, 80, seed=12)[0]


SMALL = {"n_coarse": 400, "coarse_step": 0.5, "n_refined": 800, "refined_step": 0.25,
         "refined_half_width": 0.25}


def test_projection_round_trip(gm):
    eta0 = np.random.default_rng(0).standard_normal(gm.n_eta)
    x = rebuild_track(gm, np.tile(eta0, (4, 1)))  # a record in the span of the model
    eta, resid = project(gm, x)
    assert np.allclose(eta, eta0, rtol=0, atol=1e-10)
    assert np.all(resid < 1e-10)
    # Eq 15 as written: [lambda]^{-1} [Q]^T (x - mean)
    assert np.allclose(eta, (gm.Q.T @ (x.ravel() - gm.mean)) / gm.lam, atol=1e-10)


def test_projection_residual_off_span(gm, x0):
    eta, resid = project(gm, x0)
    xc = x0.ravel() - gm.mean
    d = (xc - gm.Q @ eta).reshape(4, -1)
    ref = np.linalg.norm(d, axis=1) / np.linalg.norm(xc.reshape(4, -1), axis=1)
    assert np.allclose(resid, ref) and np.all(resid > 0.01)
    # the joint projection removes energy overall (not per channel: [U] is orthonormal jointly)
    assert np.linalg.norm(gm.Q @ eta) < np.linalg.norm(xc)
    proj = np.linalg.norm((gm.Q @ eta).reshape(4, -1), axis=1) / gm.norm_mean
    assert np.allclose(w_meas(gm, x0, "projection"), proj)
    assert np.allclose(w_meas(gm, x0), np.linalg.norm(xc.reshape(4, -1), axis=1) / gm.norm_mean)
    with pytest.raises(DataError, match=r"expected shape \(4, 80\)"):
        project(gm, x0[:, :-1])


def test_quadratic_identity_against_direct_norm(gm):
    qf = quadratic_forms(gm)
    r = np.random.default_rng(1)
    eta = gm.eta_db[r.integers(gm.n_records, size=20)]
    for k in range(4):
        G = r.standard_normal((20, gm.n_eta))
        gp = G @ qf.V[k]  # the eigenbasis coordinates drawn by sample_abc
        a = (eta @ qf.V[k]) ** 2 @ qf.mu[k]
        b = np.einsum("ij,ij->i", eta @ qf.V[k] * qf.mu[k], gp)
        c = gp**2 @ qf.mu[k]
        for d in (0.0, 0.35, 1.7):
            direct = np.linalg.norm((eta + d * G) @ gm.Qk(k).T, axis=1) ** 2
            assert np.allclose(a + 2 * d * b + d * d * c, direct, rtol=1e-10)


def test_grid_kde_equals_scipy_on_same_samples(gm, x0):
    qf = quadratic_forms(gm)
    abc = sample_abc(qf, 1500, np.random.default_rng(2))
    grids = [np.array([0.0, 0.4, 1.1]), np.array([0.2, 1.9]), np.array([0.7]),
             np.array([0.0, 0.5, 1.0, 1.5])]
    W = w_from_abc(abc, qf.norm_mean, grids)
    # far points as well: sums that underflow must fall back to the exact shifted evaluation
    for w in (w_meas(gm, x0), np.array([0.1, 4.0, 3.0, 0.2]), np.array([9.0, 12.0, 7.0, 15.0])):
        for bw in ("full", "diagonal"):
            lp = grid_logpdf(W, w, bw)
            for idx in [(0, 0, 0, 0), (2, 1, 0, 3), (1, 0, 0, 2)]:
                ref = logpdf_scipy(np.stack([W[k][idx[k]] for k in range(4)]), w, bw)
                assert np.isfinite(ref)
                assert lp[idx] == pytest.approx(ref, rel=1e-9, abs=1e-9), (bw, idx, w)
    assert grid_logpdf(W, np.array([9.0, 12.0, 7.0, 15.0])).max() < -700  # the fallback ran


def test_kernel_exp_accuracy():
    from trackuq.stats.kde_kernels import exp_nonpos

    x = -np.concatenate([np.linspace(0, 40, 200_001), np.geomspace(1e-12, 800, 20_001)])
    ref = np.exp(x)
    got = exp_nonpos(x)
    normal = ref > 1e-300
    rel = np.abs(got[normal] / ref[normal] - 1)
    assert np.max(rel) < 3e-14
    assert np.max(rel[x[normal] >= -40]) < 2e-15  # the terms that carry a kernel sum
    assert np.all(np.abs(got[~normal] - ref[~normal]) <= 1e-300)
    assert exp_nonpos(np.array([0.0]))[0] == 1.0 and exp_nonpos(np.array([-800.0]))[0] == 0.0


def test_fast_matches_naive_statistically(gm, x0):
    """At a fixed node the CRN/identity estimator and the naive one have the same law:
    compare their means over independent seeds (z-test)."""
    n, reps = 1500, 10
    s = DeltaSettings.from_config()
    qf = quadratic_forms(gm)
    wm = w_meas(gm, x0)
    for node in (np.array([0.2, 0.8, 0.5, 1.2]), np.array([1.0, 0.1, 1.5, 0.4])):
        fast = []
        for i in range(reps):
            abc = sample_abc(qf, n, np.random.default_rng(100 + i), s.block_size)
            W = w_from_abc(abc, qf.norm_mean, [np.array([v]) for v in node])
            fast.append(grid_logpdf(W, wm)[0, 0, 0, 0])
        naive = [naive_loglik(gm, x0, node, n, np.random.default_rng(200 + i))
                 for i in range(reps)]
        fast, naive = np.array(fast), np.array(naive)
        se = np.sqrt(fast.var(ddof=1) / reps + naive.var(ddof=1) / reps)
        assert abs(fast.mean() - naive.mean()) < 4 * se + 1e-3, (node, fast, naive)


def test_search_reproducible_and_json(gm, x0):
    c1 = search_delta_coarse(gm, x0, SMALL, np.random.default_rng(3))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        c2 = search_delta_coarse(gm, x0, SMALL, np.random.default_rng(3))
    finally:
        numba.set_num_threads(threads)
    assert json.dumps(c1) == json.dumps(c2)  # bitwise, whatever the thread count
    r = search_delta_refined(gm, x0, c1, SMALL, np.random.default_rng(4))
    json.dumps(r, allow_nan=False)
    assert r["settings"]["bandwidth"] == "full" and r["n_samples"] == 800
    assert r["delta_interval"] == c1["delta_interval"] and len(r["delta_interval"]) == 4
    # the profile interval holds the maximum-likelihood node (a central credible interval need
    # not, when the maximum sits at delta = 0)
    assert all(lo <= d <= hi for (lo, hi), d in zip(c1["delta_interval_profile"], c1["delta"]))
    assert len(c1["grid"][0]) == 5 and c1["n_nodes"] == 5**4


def test_grids_and_settings():
    s = DeltaSettings.from_config()
    assert (s.delta_max, s.n_coarse, s.n_refined) == (2.0, 10_000, 100_000)  # paper 5.1
    assert np.array_equal(coarse_grid(s), np.round(np.arange(21) * 0.1, 10))
    assert refined_grid(0.1, s).tolist() == [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35]
    assert refined_grid(1.0, s).size == 11
    assert refined_grid(2.0, s).tolist()[-1] == 2.0 and refined_grid(2.0, s).size == 6
    # one name per setting: the former config names are unknown keys now
    for old in ("coarse_upper", "coarse_samples", "refined_samples", "n_coarse_"):
        with pytest.raises(DataError, match=old):
            DeltaSettings.from_config({old: 3})
    with pytest.raises(DataError, match="bandwidth"):
        DeltaSettings.from_config({"bandwidth": "box"})
    with pytest.raises(DataError, match="delta_min < delta_max"):
        DeltaSettings.from_config({"delta_min": 1.0, "delta_max": 0.5})


def test_local_samples_chunking_and_statistics(gm, x0, tmp_path):
    eta, _ = project(gm, x0)
    delta = np.array([0.2, 0.9, 0.0, 1.5])
    full = sample_local(gm, eta, delta, 10, 42, "S007", 3)
    parts = np.concatenate([sample_local(gm, eta, delta, 4, 42, "S007", 3),
                            sample_local(gm, eta, delta, 6, 42, "S007", 3, start=4)])
    assert np.array_equal(full, parts)
    g7 = label_rng(42, "local", "S007", 7).standard_normal((4, gm.n_eta))
    assert np.array_equal(full[7], eta[None, :] + delta[:, None] * g7)
    # common random numbers across tau: realization i of tau 4 shares G_i with tau 3
    eta4 = eta + 0.3
    at4 = sample_local(gm, eta4, delta, 10, 42, "S007", 4)
    np.testing.assert_allclose(at4 - eta4, full - eta, atol=1e-12)
    assert not np.array_equal(full, sample_local(gm, eta, delta, 10, 42, "S008", 3))
    big = sample_local(gm, eta, delta, 400, 1, "S1", 0)
    sd = (big - eta).std(axis=(0, 2))
    assert np.allclose(sd, delta, atol=0.03)
    # realization in physical units
    tr = rebuild_track(gm, full[0])
    assert tr.shape == (4, gm.n_points)
    tr0 = rebuild_track(gm, np.tile(eta, (4, 1)))
    assert np.allclose(tr[2], tr0[2])  # delta_cant = 0: the projection itself
    p = tmp_path / "loc.h5"
    save_local_samples(p, full, stretch_id="S007", tau=3, delta=delta, seed=42, eta_meas=eta)
    back = load_local_samples(p)
    assert np.array_equal(back["coords"], full) and back["coords"].dtype == np.float64
    assert (back["stretch"], back["tau"], back["seed"]) == ("S007", 3, 42)
    assert np.array_equal(back["delta"], delta) and np.array_equal(back["eta_meas"], eta)
    with pytest.raises(DataError, match="delta_opt"):
        sample_local(gm, eta, [0.1, 0.2], 2, 1, "S", 0)


def test_figures_write_png(gm, x0, tmp_path):
    from trackuq.report.figures.local_model import plot_figure1, plot_figure2, plot_figure6
    from trackuq.track_model.local_model import sample_w

    deltas = np.array([0.0, 0.5, 1.0, 1.5])
    W = sample_w(gm, [deltas] * 4, 500, np.random.default_rng(0))
    plot_figure1(deltas, W[1], 1.0, tmp_path / "f1.png", w_meas=w_meas(gm, x0)[1])
    eta, _ = project(gm, x0)
    coords = sample_local(gm, eta, [0.2, 0.5, 0.3, 0.4], 30, 0, "S", 0)
    tracks = np.stack([rebuild_track(gm, c)[1] for c in coords])
    s = np.arange(gm.n_points) * gm.step_m
    plot_figure2(s, tracks, x0[1], tmp_path / "f2.png")
    c = search_delta_coarse(gm, x0, SMALL, np.random.default_rng(3))
    plot_figure6({k: (v["delta"], v["loglik"]) for k, v in c["sections"].items()}, c["delta"],
                 tmp_path / "f6.png")
    for name in ("f1.png", "f2.png", "f6.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="realizations"):
        plot_figure2(s, tracks[:, :-1], x0[1], tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def test_workflow_entry_points(gm, x0, tmp_path):
    from trackuq.report.figures.local_model import plot_local_band, plot_loglik_sections, plot_w_pdf
    from trackuq.track_model.local_model import load_sample_chunks

    s = DeltaSettings.from_config({"delta_max": 1.0, "n_coarse": 300, "n_refined": 400,
                                   "coarse_step": 0.5, "bandwidth": "diagonal"})
    assert (s.delta_max, s.n_coarse, s.n_refined) == (1.0, 300, 400)
    c = search_delta_coarse(gm, x0, s, np.random.default_rng(0))
    r = search_delta_refined(gm, x0, c, s, np.random.default_rng(1))
    eta, _ = project(gm, x0)
    whole = sample_local(gm, eta, r["delta_opt"], range(0, 6), 3, "S1", 0)
    paths = []
    for a, b in ((3, 6), (0, 3)):
        p = tmp_path / f"chunk_{a}.h5"
        save_local_samples(p, sample_local(gm, eta, r["delta_opt"], range(a, b), 3, "S1", 0),
                           stretch_id="S1", tau=0, delta=r["delta_opt"], seed=3, start=a)
        paths.append(p)
    assert load_local_samples(paths[0])["start"] == 3
    assert np.array_equal(load_sample_chunks(paths), whole)
    with pytest.raises(DataError, match="expected 0"):
        load_sample_chunks(paths[:1])
    plot_local_band(gm, whole, x0, tmp_path / "f2.png")
    plot_w_pdf(gm, x0, r, np.random.default_rng(2), tmp_path / "f1.png", n=300)
    plot_loglik_sections(r, tmp_path / "f6.png")
    assert all((tmp_path / f).stat().st_size > 1000 for f in ("f1.png", "f2.png", "f6.png"))


def test_scaled_model_projection_and_diagonal_search(x0):
    gm_s = build_global_model(fields(300, 80, seed=11), 0.9, per_channel_scaling="rms")
    eta0 = np.random.default_rng(4).standard_normal(gm_s.n_eta)
    x = rebuild_track(gm_s, np.tile(eta0, (4, 1)))
    eta, resid = project(gm_s, x)
    assert np.allclose(eta, eta0, atol=1e-10) and np.all(resid < 1e-10)
    # naive and fast agree in law on the scaled model too (quadratic identity in mm)
    qf = quadratic_forms(gm_s)
    node = np.array([0.5, 0.5, 1.0, 0.2])
    abc = sample_abc(qf, 20_000, np.random.default_rng(5))
    W = w_from_abc(abc, qf.norm_mean, [np.array([v]) for v in node])
    fast = grid_logpdf(W, w_meas(gm_s, x0), "diagonal")[0, 0, 0, 0]
    naive = naive_loglik(gm_s, x0, node, 20_000, np.random.default_rng(6), bandwidth="diagonal")
    assert fast == pytest.approx(naive, abs=0.5)  # MC std of each ~0.15; delta x1.2 moves 0.8
    s = dict(SMALL, bandwidth="diagonal", w_meas_from="projection")
    c = search_delta_coarse(gm_s, x0, s, np.random.default_rng(7))
    assert c["settings"]["bandwidth"] == "diagonal" and "off-diagonals zeroed" in c["kde"]
    assert np.allclose(c["w_meas"], w_meas(gm_s, x0, "projection"))


# ---------------------------------------------------------------- delta interval, calibrated
@pytest.fixture(scope="module")
def split_line():
    """A global model of 300 records and 60 held-out records (stretches it never saw)."""
    recs = fields(360, 80, seed=11)
    return build_global_model(recs[:300], energy_fraction=0.9), recs[300:]


SBC_SETTINGS = {"coarse_step": 0.25, "n_coarse": 5000, "interval_level": 0.9}


@pytest.mark.slow
def test_delta_interval_coverage_by_simulation_based_calibration(split_line, seed):
    """150 draws, delta ~ U[0, 2]^4, eta from held-out records, G fresh, seed from the fixture: the
    600 intervals (4 components) cover the truth at 0.80-0.97 for a nominal 0.90, and within
    +-4 standard errors of 0.90 (0.85-0.95; measured 0.91 over 400 intervals at n_coarse
    10,000). Tried breaks: the posterior from the squared likelihood (intervals too narrow)
    covers 0.82 and fails the +-4 SE band."""
    from trackuq.calibration import model_checks

    gm, heldout = split_line
    s = DeltaSettings.from_config(SBC_SETTINGS)
    res = model_checks.delta_sbc(gm, heldout, s, 150, seed)
    assert 0.80 <= res["coverage_all"] <= 0.97, (seed, res["coverage"])
    assert 0.85 <= res["coverage_all"] <= 0.95, (seed, res["coverage"])
    # the conservative alternative: profile intervals, clamped at the domain's ends
    prof = np.mean([(r["interval_profile"][:, 0] - 1e-9 <= r["delta_true"])
                    & (r["delta_true"] <= r["interval_profile"][:, 1] + 1e-9)
                    for r in res["rows"]])
    assert 0.88 <= prof <= 1.0, (seed, prof)


def test_propagated_deltas_follow_the_marginal_posterior(gm, x0):
    s = DeltaSettings.from_config(dict(SMALL, propagate=True))
    c = search_delta_coarse(gm, x0, s, np.random.default_rng(3))
    r = search_delta_refined(gm, x0, c, s, np.random.default_rng(4))
    d = realization_deltas(r, range(0, 4000), 9, "S1")
    assert d.shape == (4000, 4) and np.all((d >= 0) & (d <= 2))
    # realization i's delta does not depend on the chunk, and is shared by every tau
    np.testing.assert_array_equal(d[1000:1010], realization_deltas(r, range(1000, 1010), 9, "S1"))
    for k, name in enumerate(r["channels"]):
        lo, hi = r["delta_interval_posterior"][k]
        inside = np.mean((d[:, k] >= lo) & (d[:, k] <= hi))
        assert 0.86 <= inside <= 0.94, (name, inside)  # the draws follow the posterior
    fixed = realization_deltas({**r, "settings": dict(r["settings"], propagate=False)},
                               range(3), 9, "S1")
    assert np.array_equal(fixed, np.tile(r["delta_opt"], (3, 1)))
    eta, _ = project(gm, x0)
    coords = sample_local(gm, eta, d[:5], range(0, 5), 9, "S1", 2)
    g1 = label_rng(9, "local", "S1", 1).standard_normal((4, gm.n_eta))
    np.testing.assert_allclose(coords[1], eta[None, :] + d[1][:, None] * g1)


def test_same_tau_reference_uses_only_that_inspection(tmp_path):
    from trackuq.data.measurements import write_measurement
    from trackuq.track_model.global_model import read_database
    from trackuq.track_model.local_model import reference_rows

    paths = []
    for i, rec in enumerate(fields(40, 41, seed=5)):
        p = tmp_path / "measurements" / f"S{i // 2:03d}" / f"tau_{i % 2}.csv"
        write_measurement(p, 0.5, rec)
        paths.append(p)
    gm = build_global_model(read_database(paths), 0.9)
    assert gm.record_tau.tolist() == [0,
                                      1] * 20 and gm.record_stretch[:3] == ["S000"] * 2 + ["S001"]
    assert reference_rows(gm, "all") is None
    assert reference_rows(gm, "same_tau", 1).tolist() == list(range(1, 40, 2))
    x = read_database(paths[:1])[0]
    s = dict(SMALL, reference="same_tau")
    c = search_delta_coarse(gm, x, s, np.random.default_rng(0))
    assert c["reference"] == "same_tau" and c["reference_records"] == 20
    with pytest.raises(DataError, match="tau 5"):
        search_delta_coarse(gm, x, s, np.random.default_rng(0), tau=5)
    bare = build_global_model(fields(30, 41, seed=6), 0.9)
    with pytest.raises(DataError, match="no record labels"):
        reference_rows(bare, "same_tau")
