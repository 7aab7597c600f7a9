"""Global model (Eqs 3-7): PCA properties, energy rule, both eigen-sides, HDF5 round trip."""

import json

import h5py
import numpy as np
import pytest

from trackuq.errors import DataError
from trackuq.track_model.global_model import (
    GlobalModel,
    build_global_model,
    load_database,
    n_modes_for_energy,
    read_database,
    save_database,
)


def random_field_records(n_rec, n_pts, seed, corr=(8.0, 15.0, 6.0, 4.0), amp=(1.0, 2.0, 0.7, 0.5)):
    """Smooth non-Gaussian random fields (n_rec, 4, n_pts) in mm: Gaussian-filtered white noise
    with a random amplitude per record (a scale mixture, so eta is non-Gaussian)."""
    r = np.random.default_rng(seed)
    s = np.arange(n_pts)
    out = np.empty((n_rec, 4, n_pts))
    for k in range(4):
        kern = np.exp(-0.5 * ((s - s.mean()) / corr[k]) ** 2)
        white = r.standard_normal((n_rec, n_pts))
        f = np.fft.irfft(np.fft.rfft(white, axis=1) * np.fft.rfft(np.fft.ifftshift(kern)), n_pts,
                         axis=1)
        f /= f.std()
        out[:, k] = amp[k] * f * r.lognormal(0.0, 0.4, size=(n_rec, 1))
    out += 0.3 * np.sin(2 * np.pi * s / n_pts)[None, None, :]  # a non-zero mean
    return out


@pytest.fixture(scope="module")
def records():
    return random_field_records(400, 150, seed=1)


@pytest.fixture(scope="module")
def gm(records):
    return build_global_model(records, energy_fraction=0.95, step_m=0.5)


def test_modes_orthonormal_and_eta_standardised(gm, records):
    assert np.allclose(gm.U.T @ gm.U, np.eye(gm.n_eta), atol=1e-10)
    assert np.all(np.diff(gm.lam) <= 0) and gm.lam[-1] > 0
    assert np.allclose(gm.eta_db.mean(axis=0), 0.0, atol=1e-10)
    assert np.allclose(np.cov(gm.eta_db, rowvar=False), np.eye(gm.n_eta), atol=1e-8)
    assert np.allclose(gm.mean, records.reshape(len(records), -1).mean(axis=0))


def test_against_direct_covariance_eigendecomposition(gm, records):
    X = records.reshape(len(records), -1)
    C = np.cov(X, rowvar=False)
    w, V = np.linalg.eigh(C)
    w, V = w[::-1], V[:, ::-1]
    assert np.allclose(gm.lam, w[: gm.n_eta], rtol=1e-9)
    # same subspace (eigenvectors up to sign)
    assert np.allclose(np.abs(np.sum(gm.U * V[:, : gm.n_eta], axis=0)), 1.0, atol=1e-6)
    # the energy rule: smallest N reaching 95 % of the trace
    frac = np.cumsum(w) / w.sum()
    assert frac[gm.n_eta - 1] >= 0.95 > frac[gm.n_eta - 2]
    assert gm.energy_captured == pytest.approx(frac[gm.n_eta - 1], rel=1e-10)


def test_covariance_side_gives_same_model():
    rec = random_field_records(700, 60, seed=2)  # 700 records > 240 dims: covariance side
    gm1 = build_global_model(rec, 0.9)
    gm2 = build_global_model(rec.copy(), 0.9)  # bitwise deterministic
    X = rec.reshape(700, -1)
    w = np.linalg.eigvalsh(np.cov(X, rowvar=False))[::-1]
    assert np.allclose(gm1.lam, w[: gm1.n_eta], rtol=1e-9)
    assert np.allclose(np.cov(gm1.eta_db, rowvar=False), np.eye(gm1.n_eta), atol=1e-8)
    assert np.array_equal(gm1.U, gm2.U)


def test_max_modes_and_energy_helper():
    assert n_modes_for_energy(np.array([5.0, 3.0, 2.0]), 10.0, 0.8) == 2
    assert n_modes_for_energy(np.array([5.0, 3.0, 2.0]), 10.0, 0.81) == 3
    assert n_modes_for_energy(np.array([5.0, 3.0, 2.0]), 10.0, 1.0) == 3
    gm = build_global_model(random_field_records(100, 50, seed=3), 0.99, max_modes=7)
    assert gm.n_eta == 7


def test_residual_and_norm_mean(gm, records):
    X = records.reshape(len(records), -1)
    Xc = X - gm.mean
    P = Xc @ gm.U @ gm.U.T
    for k in range(4):
        sl = gm.channel_slice(k)
        ref = np.linalg.norm(Xc[:, sl] - P[:, sl]) / np.linalg.norm(Xc[:, sl])
        assert gm.residual[k] == pytest.approx(ref, rel=1e-9)
        assert gm.norm_mean[k] == pytest.approx(np.linalg.norm(P[:, sl], axis=1).mean(), rel=1e-9)
    assert np.allclose(gm.Q, gm.U * np.sqrt(gm.lam))


def test_rms_scaling_keeps_small_channels():
    rec = random_field_records(300, 100, seed=4, amp=(1.0, 4.0, 0.2, 0.05))
    plain = build_global_model(rec, 0.9)
    scaled = build_global_model(rec, 0.9, per_channel_scaling="rms")
    assert scaled.residual[3] < plain.residual[3]
    # eta_db still standardised, Q in mm reconstructs the records in the span
    assert np.allclose(np.cov(scaled.eta_db, rowvar=False), np.eye(scaled.n_eta), atol=1e-8)
    Xc = rec.reshape(300, -1) - scaled.mean
    recon = scaled.eta_db @ scaled.Q.T
    assert np.linalg.norm(Xc - recon) / np.linalg.norm(Xc) < 0.5


def test_save_load_roundtrip(gm, tmp_path):
    p = tmp_path / "sub" / "gm.h5"
    gm.save(p)
    back = GlobalModel.load(p)
    for name in ("mean", "U", "lam", "eta_db", "norm_mean", "residual", "scale"):
        assert np.array_equal(getattr(back, name), getattr(gm, name)), name
    assert (back.n_points, back.step_m, back.units, back.scaling) == (150, 0.5, "mm", "none")
    with h5py.File(p) as f:
        assert f.attrs["units"] == "mm" and f.attrs["energy_fraction"] == 0.95
    assert not list(p.parent.glob("*.part"))


def test_bad_input(tmp_path):
    with pytest.raises(DataError, match="shape"):
        build_global_model(np.zeros((10, 3, 20)), 0.9)
    rec = random_field_records(10, 20, seed=5)
    rec[2, 1, 7] = np.nan
    with pytest.raises(DataError, match="record 2, channel vertical, point 7"):
        build_global_model(rec, 0.9)
    with pytest.raises(ValueError, match="energy_fraction"):
        build_global_model(random_field_records(10, 20, seed=5), 1.5)
    bad = tmp_path / "x.h5"
    with h5py.File(bad, "w") as f:
        f.attrs["format"] = "other"
    with pytest.raises(DataError, match="format"):
        GlobalModel.load(bad)


def test_read_database_and_summary(tmp_path):
    from trackuq.data.measurements import write_measurement

    rec = random_field_records(6, 41, seed=7) * 3
    paths = []
    for i, r in enumerate(rec):
        p = tmp_path / f"S{i}" / "tau_0.csv"
        write_measurement(p, 0.5, r)
        paths.append(p)
    db = read_database(paths)
    assert db.shape == (6, 4, 41) and db.step_m == 0.5
    assert np.allclose(np.asarray(db), rec, atol=1e-3)
    gm = build_global_model(db, 0.9, per_channel_scaling="rms")
    assert gm.step_m == 0.5 and gm.length_m == 20.0
    summ = gm.summary()
    assert summ["n_records"] == 6 and set(summ["pca_residual"]) == set(gm.channels)
    short = tmp_path / "short.csv"
    write_measurement(short, 0.5, rec[0][:, :30])
    # a bad record is left out of the line-level model and reported, not fatal
    db2 = read_database(paths + [short])
    assert db2.shape == (6, 4, 41)
    assert len(db2.skipped) == 1 and db2.skipped[0][0].endswith("short.csv")
    assert "expected the stretch length" in db2.skipped[0][1]
    with pytest.raises(DataError, match="none of the 1 measurement files"):
        read_database([short.with_name("missing.csv")])


def test_the_collected_database_gives_the_model_it_was_read_for(tmp_path):
    """The one-file database (what the workflow's model reads) returns the records, h, labels
    and left-out files read from the inspection files, and the same model bit for bit.
    Broken once: with the records saved as float32 the arrays differed and the test failed."""
    from trackuq.data.measurements import measurement_path, write_measurement

    rec = random_field_records(6, 41, seed=11) * 3
    paths = []
    for i, r in enumerate(rec):
        p = measurement_path(tmp_path, f"S{i // 3:04d}", i % 3)
        write_measurement(p, 0.5, r)
        paths.append(p)
    short = measurement_path(tmp_path, "S0009", 0)
    write_measurement(short, 0.5, rec[0][:, :30])
    db = read_database(paths + [short])
    save_database(db, tmp_path / "database.h5")
    back = load_database(tmp_path / "database.h5")
    assert np.array_equal(np.asarray(back), np.asarray(db)) and back.dtype == db.dtype
    assert back.step_m == db.step_m == 0.5
    assert back.stretch_ids == db.stretch_ids == ["S0000"] * 3 + ["S0001"] * 3
    assert np.array_equal(back.taus, db.taus) and back.taus.dtype == np.int64
    assert back.skipped == db.skipped and len(back.skipped) == 1
    one, two = (build_global_model(r, 0.9, per_channel_scaling="rms", heldout_folds=2)
                for r in (db, back))
    for name in ("mean", "U", "lam", "eta_db", "residual", "record_residual_heldout",
                 "heldout_energy"):
        assert np.array_equal(getattr(one, name), getattr(two, name), equal_nan=True), name
    assert json.dumps(one.summary()) == json.dumps(two.summary())  # NaN-safe
    (tmp_path / "other.h5").write_bytes(b"")
    with pytest.raises(DataError, match="other.h5"):
        load_database(tmp_path / "other.h5")
    with pytest.raises(DataError, match="format"):
        load_database(_model_file(tmp_path))


def _model_file(tmp_path):
    """A global-model file: HDF5, but not a database."""
    path = tmp_path / "model.h5"
    build_global_model(random_field_records(8, 20, seed=2), 0.9).save(path)
    return path


def _labelled(records, n_tau):
    """Records as read from the data layout: stretch i // n_tau, inspection i % n_tau."""
    from trackuq.track_model.global_model import Records

    rec = np.asarray(records).view(Records)
    rec.stretch_ids = [f"S{i // n_tau:04d}" for i in range(len(rec))]
    rec.taus = np.arange(len(rec)) % n_tau
    return rec


def test_heldout_residual_leaves_whole_stretches_out():
    """Stretches repeated over 3 inspections (the same field plus noise): in-sample PCA
    learns each stretch's own pattern, so its residual is far below the held-out one; the
    held-out figure equals a direct leave-fold-out computation."""
    base = random_field_records(60, 80, seed=8)
    noise = np.random.default_rng(9).normal(0, 0.3, (180, 4, 80))
    rec = _labelled(np.repeat(base, 3, axis=0) + noise, 3)
    gm = build_global_model(rec, 0.99, per_channel_scaling="rms", heldout_folds=4)
    assert gm.residual_heldout is not None and np.all(gm.residual_heldout > 2 * gm.residual)
    assert gm.record_residual_heldout.shape == (180, 4)
    # direct: fold 1 holds stretches S0001, S0005, ... (sorted ids dealt round-robin)
    fold = np.array([int(s[1:]) % 4 == 1 for s in rec.stretch_ids])
    sub = build_global_model(np.asarray(rec)[~fold], 1.0, per_channel_scaling="rms",
                             max_modes=gm.n_eta)
    assert sub.n_eta == gm.n_eta
    held = np.asarray(rec)[fold]
    from trackuq.track_model.local_model import project

    for i in (0, 7):
        _, r = project(sub, held[i])
        np.testing.assert_allclose(gm.record_residual_heldout[np.flatnonzero(fold)[i]], r,
                                   rtol=1e-8)
    s = gm.summary()
    assert set(s["pca_residual_heldout"]) == set(gm.channels) and s["heldout_folds"] == 4
    # N_eta by the held-out energy: the smallest N reaching 99 % of the largest model's
    gh = build_global_model(rec, 0.99, per_channel_scaling="rms", heldout_folds=4,
                            n_eta_rule="heldout")
    assert gh.n_eta_rule == "heldout"
    e = gh.heldout_energy
    assert np.all(np.diff(e) >= -1e-12) and e[gh.n_eta - 1] >= 0.99 * e[-1] > e[gh.n_eta - 2]
    # its held-out residuals (the folds refitted for that N) equal the direct computation too
    assert gh.n_eta != gm.n_eta
    sub = build_global_model(np.asarray(rec)[~fold], 1.0, per_channel_scaling="rms",
                             max_modes=gh.n_eta)
    for i in (0, 7):
        _, r = project(sub, held[i])
        np.testing.assert_allclose(gh.record_residual_heldout[np.flatnonzero(fold)[i]], r,
                                   rtol=1e-8)
    with pytest.raises(DataError, match="heldout_folds >= 2"):
        build_global_model(rec, 0.99, n_eta_rule="heldout")


def test_labels_and_heldout_survive_the_file(tmp_path):
    rec = _labelled(random_field_records(40, 30, seed=10), 2)
    gm = build_global_model(rec, 0.9, heldout_folds=3)
    gm.save(tmp_path / "gm.h5")
    back = GlobalModel.load(tmp_path / "gm.h5")
    assert back.record_stretch == rec.stretch_ids and back.record_tau.tolist() == rec.taus.tolist()
    np.testing.assert_array_equal(back.record_residual_heldout, gm.record_residual_heldout)
    assert back.record_index("S0003", 1) == 7 and back.record_index("S0003", 5) is None
    from trackuq.track_model.global_model import projection_residual_table

    table = projection_residual_table(back, [
        {"stretch_id": "S0003", "tau": 1, "residual": dict(zip(gm.channels, [0.1] * 4))},
        {"stretch_id": "S0003", "tau": 5, "residual": dict(zip(gm.channels, [0.2] * 4))}])
    assert table["in_database"].tolist() == [True, False]
    assert table.loc[0, "heldout_residual_lateral"] == gm.record_residual_heldout[7, 0]
    assert table.loc[1, "heldout_residual_gauge"] == 0.2  # outside the database: already held out


def test_settings_come_from_the_schema():
    from trackuq.track_model.global_model import GlobalModelSettings

    s = GlobalModelSettings.from_config({"max_tau": 12})
    assert s.build_arguments() == {"energy_fraction": 0.99, "max_modes": None,
                                   "per_channel_scaling": "rms", "heldout_folds": 5,
                                   "n_eta_rule": "energy"}
    with pytest.raises(DataError, match="n_eta_rule"):
        GlobalModelSettings.from_config({"n_eta_rule": "aic"})


@pytest.mark.parametrize("section", ["global_model", "delta", "output_noise"])
def test_config_yaml_repeats_the_schema_defaults(section):
    """config/config.yaml lists every key of the statistical models' sections at its schema
    default (one home for defaults; the file shows them)."""
    from pathlib import Path

    import yaml

    from trackuq.settings import defaults

    config = yaml.safe_load(
        (Path(__file__).resolve().parents[1] / "config/config.yaml").read_text())
    assert config[section] == defaults(section)


def test_warns_when_new_stretches_are_not_represented():
    """White-noise records share no pattern: the held-out model captures almost none of a new
    stretch's energy, and the summary says so (before: no warning at 7.8 % captured). Smooth
    records of the same family (the fixture's) are represented and give no warning. Broken once
    (thresholds at 0 and 10, i.e. never warn): the first assertion failed."""
    rng = np.random.default_rng(3)
    white = _labelled(rng.standard_normal((60, 4, 80)), 3)
    gm = build_global_model(white, 0.99, per_channel_scaling="rms", heldout_folds=4)
    warnings_ = gm.summary()["warnings"]
    assert len(
        warnings_) == 1 and "does not represent stretches it was not built on" in warnings_[0]
    smooth = _labelled(random_field_records(60, 80, seed=8), 3)
    good = build_global_model(smooth, 0.99, per_channel_scaling="rms", heldout_folds=4)
    assert good.summary()["warnings"] == [], good.summary()
    assert build_global_model(smooth, 0.99).summary()["warnings"] == []   # no folds: no claim
