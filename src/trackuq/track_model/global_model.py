"""Global stochastic model of the track irregularities (paper section 3.3, Eqs 3-7).

All stretches and all inspections of a line are treated as independent realizations of the
random vector X = (X^1, X^2, X^3, X^4) in R^{4 n_pts} (Eq 4, channel-major: index k * n_pts + n).
X is centred by its empirical mean (Eq 3) and reduced by a truncated principal component
decomposition X ~ [Q] eta, [Q] = [U][lambda]^{1/2} (Eqs 5-7), N_eta chosen by an energy-fraction
rule. The database projections eta_db are kept: the eta generator of the local model is a plain
bootstrap of them (measured: a smoothed bootstrap degenerates in ~200 dimensions).

Units are millimetres throughout (the data contract's unit).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import h5py
import numpy as np
import pandas as pd
import scipy.linalg

from trackuq import CHANNELS
from trackuq.data.measurements import TAU_FILE_PATTERN, read_records
from trackuq.errors import DataError
from trackuq.io import atomic_path
from trackuq.settings import SectionSettings

#: Allowed values of ``per_channel_scaling``: "none" is the paper's joint PCA in mm; "rms"
#: divides each channel by its database RMS before the PCA so the small channels (gauge, cant)
#: are not left to the residual. [Q] is always returned in mm.
SCALINGS = ("none", "rms")

_FORMAT = "trackuq.global_model/1"  # a file-format id, kept when the module moved
N_ETA_RULES = ("energy", "heldout")
#: Below this held-out captured energy fraction, or above this held-out residual of a channel,
#: the model is said not to represent new stretches (estimates: the embedded line's model
#: captures 63 % with residuals up to 0.72, docs/validation.md "Global model").
MIN_HELDOUT_ENERGY = 0.5
MAX_HELDOUT_RESIDUAL = 0.9


@dataclass(frozen=True)
class GlobalModelSettings(SectionSettings):
    """The keys of the ``global_model`` config section (types, ranges, defaults and meaning in
    the schema); ``max_tau`` selects the database files, the others go to
    :func:`build_global_model`."""

    SECTION: ClassVar[str] = "global_model"
    energy_fraction: float
    max_modes: int | None
    per_channel_scaling: str
    max_tau: int | None
    heldout_folds: int
    n_eta_rule: str

    def build_arguments(self) -> dict:
        """Keyword arguments of :func:`build_global_model`."""
        return {"energy_fraction": self.energy_fraction, "max_modes": self.max_modes,
                "per_channel_scaling": self.per_channel_scaling,
                "heldout_folds": self.heldout_folds, "n_eta_rule": self.n_eta_rule}


@dataclass
class GlobalModel:
    """PCA model of the centred irregularity vector (Eqs 5-7), arrays in mm.

    ``U`` holds the orthonormal modes of the (possibly channel-scaled) covariance and ``lam`` its
    eigenvalues; ``scale`` (4 n_pts,) the per-entry scaling (ones for the paper's model), so that
    X - mean ~ [Q] eta with [Q] = diag(scale) [U] [lambda]^{1/2}.
    """

    mean: np.ndarray  # (4 n_pts,) mm
    U: np.ndarray  # (4 n_pts, N_eta)
    lam: np.ndarray  # (N_eta,)
    eta_db: np.ndarray  # (n_records, N_eta), centred, unit sample covariance
    norm_mean: np.ndarray  # (4,) E{||X^k||} of the model X^k = [Q^k] eta (Eq 12), mm
    residual: np.ndarray  # (4,) database PCA residual per channel, relative (see build)
    n_points: int
    step_m: float
    energy_fraction: float
    energy_captured: float
    scaling: str = "none"
    scale: np.ndarray | None = None  # (4 n_pts,)
    units: str = "mm"
    channels: tuple = CHANNELS
    #: stretch id and tau of every database record (None when built from bare arrays)
    record_stretch: list | None = None
    record_tau: np.ndarray | None = None
    #: held-out PCA residual (leave-stretches-out, see :func:`heldout_pca`): per channel over
    #: the database (4,), and per record (n_records, 4); None when not computed
    residual_heldout: np.ndarray | None = None
    record_residual_heldout: np.ndarray | None = None
    heldout_folds: int = 0
    #: held-out captured energy fraction against N = 1..len (for the N_eta rule)
    heldout_energy: np.ndarray | None = None
    n_eta_rule: str = "energy"
    _Q: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.scale is None:
            self.scale = np.ones_like(self.mean)

    @property
    def length_m(self) -> float:
        """Stretch length S = (n_points - 1) h."""
        return (self.n_points - 1) * self.step_m

    @property
    def n_eta(self) -> int:
        return int(self.lam.size)

    @property
    def n_records(self) -> int:
        return int(self.eta_db.shape[0])

    @property
    def Q(self) -> np.ndarray:
        """[Q] = diag(scale) [U] [lambda]^{1/2} (Eq 7), (4 n_pts, N_eta), mm."""
        if self._Q is None:
            self._Q = (self.scale[:, None] * self.U) * np.sqrt(self.lam)[None, :]
        return self._Q

    def channel_slice(self, k: int) -> slice:
        """Rows of channel k (0-based, order CHANNELS) in the stacked vector (Eq 4)."""
        return slice(k * self.n_points, (k + 1) * self.n_points)

    def Qk(self, k: int) -> np.ndarray:
        """[Q^k], the rows of [Q] for channel k (Eq 8)."""
        return self.Q[self.channel_slice(k)]

    def summary(self) -> dict:
        """JSON-able facts about the model (for the workflow's summary and logs)."""
        out = {
            "n_records": self.n_records, "n_points": self.n_points, "step_m": self.step_m,
            "length_m": self.length_m, "n_eta": self.n_eta, "n_eta_rule": self.n_eta_rule,
            "energy_fraction": self.energy_fraction, "energy_captured": self.energy_captured,
            "per_channel_scaling": self.scaling, "units": self.units,
            "norm_mean_mm": dict(zip(self.channels, map(float, self.norm_mean))),
            "pca_residual": dict(zip(self.channels, map(float, self.residual))),
            "pca_residual_heldout": (None if self.residual_heldout is None else
                                     dict(zip(self.channels, map(float, self.residual_heldout)))),
            "heldout_folds": self.heldout_folds,
            "heldout_energy_captured": self.heldout_captured(),
            "largest_eigenvalues": [float(v) for v in self.lam[:10]],
        }
        out["warnings"] = self.representation_warnings()
        return out

    def heldout_captured(self) -> float | None:
        """Held-out captured energy fraction at N_eta modes (a fold's model may have fewer
        modes than N_eta: its largest one then)."""
        if self.heldout_energy is None or len(self.heldout_energy) == 0:
            return None
        return float(self.heldout_energy[min(self.n_eta, len(self.heldout_energy)) - 1])

    def representation_warnings(self) -> list[str]:
        """Sentences saying when the held-out residual shows that the model does not represent
        a new stretch: the local model of a target then rests on its noise term delta rather
        than on the line's modes. Empty without held-out folds."""
        captured = self.heldout_captured()
        if captured is None or self.residual_heldout is None:
            return []
        poor = [c for c, r in zip(self.channels, self.residual_heldout)
                if r > MAX_HELDOUT_RESIDUAL]
        out = []
        if captured < MIN_HELDOUT_ENERGY or poor:
            residuals = ", ".join(f"{c} {r:.2f}" for c, r in
                                  zip(self.channels, self.residual_heldout))
            out.append(
                f"the global model captures {captured:.1%} of a new stretch's energy (held-out "
                f"residual {residuals}): it does not represent stretches it was not built on, "
                f"so the local models rest on their noise term delta. Build it on more "
                f"stretches and inspections of the line (global_model.max_tau, the data "
                f"folder), or raise energy_fraction / use n_eta_rule: heldout.")
        return out

    def record_index(self, stretch_id: str, tau: int) -> int | None:
        """Row of record (stretch, tau) in the database, None if it is not in it."""
        if self.record_stretch is None:
            return None
        for i, (s, t) in enumerate(zip(self.record_stretch, self.record_tau)):
            if s == str(stretch_id) and int(t) == int(tau):
                return i
        return None

    # ------------------------------------------------------------------ HDF5
    def save(self, path: str | os.PathLike) -> None:
        """Write the model to HDF5 atomically (float64 datasets, settings as attributes)."""
        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = _FORMAT
                f.attrs["units"] = self.units
                f.attrs["channels"] = ",".join(self.channels)
                f.attrs["n_points"] = self.n_points
                f.attrs["step_m"] = self.step_m
                f.attrs["n_eta"] = self.n_eta
                f.attrs["n_records"] = self.n_records
                f.attrs["energy_fraction"] = self.energy_fraction
                f.attrs["energy_captured"] = self.energy_captured
                f.attrs["per_channel_scaling"] = self.scaling
                f.attrs["equations"] = "Lestoille et al. 2016, Eqs 3-7; Q = diag(scale) U lam^1/2"
                for name, arr, unit in (
                    ("mean", self.mean, "mm"),
                    ("U", self.U, "1"),
                    ("lam", self.lam, "mm^2 (scaled units if per_channel_scaling != none)"),
                    ("eta_db", self.eta_db, "1"),
                    ("norm_mean", self.norm_mean, "mm"),
                    ("residual", self.residual, "1"),
                    ("scale", self.scale, "mm per scaled unit"),
                ):
                    d = f.create_dataset(name, data=np.asarray(arr, dtype=np.float64))
                    d.attrs["units"] = unit
                f.attrs["n_eta_rule"] = self.n_eta_rule
                f.attrs["heldout_folds"] = self.heldout_folds
                if self.record_stretch is not None:
                    f.create_dataset("record_stretch", data=np.array(self.record_stretch,
                                                                     dtype=h5py.string_dtype()))
                    f.create_dataset("record_tau", data=np.asarray(self.record_tau, dtype=np.int64))
                for name, arr in (("residual_heldout", self.residual_heldout),
                                  ("record_residual_heldout", self.record_residual_heldout),
                                  ("heldout_energy", self.heldout_energy)):
                    if arr is not None:
                        f.create_dataset(name, data=np.asarray(arr, dtype=np.float64))

    @classmethod
    def load(cls, path: str | os.PathLike) -> GlobalModel:
        """Read a model written by :meth:`save`; a foreign or incomplete file raises DataError."""
        need = ("mean", "U", "lam", "eta_db", "norm_mean", "residual", "scale")
        with _open_checked(path, "HDF5 global model", _FORMAT, need) as f:
            a = {n: f[n][...] for n in need}
            opt = {n: (f[n][...] if n in f else None)
                   for n in ("residual_heldout", "record_residual_heldout", "heldout_energy",
                             "record_tau")}
            stretches = ([s.decode() if isinstance(s, bytes) else str(s)
                          for s in f["record_stretch"][...]] if "record_stretch" in f else None)
            extra = {"n_eta_rule": str(f.attrs.get("n_eta_rule", "energy")),
                     "heldout_folds": int(f.attrs.get("heldout_folds", 0))}
            gm = cls(
                mean=a["mean"], U=a["U"], lam=a["lam"], eta_db=a["eta_db"],
                norm_mean=a["norm_mean"], residual=a["residual"],
                n_points=int(f.attrs["n_points"]), step_m=float(f.attrs["step_m"]),
                energy_fraction=float(f.attrs["energy_fraction"]),
                energy_captured=float(f.attrs["energy_captured"]),
                scaling=str(f.attrs["per_channel_scaling"]), scale=a["scale"],
                units=str(f.attrs["units"]), channels=tuple(str(f.attrs["channels"]).split(",")),
                record_stretch=stretches, record_tau=opt["record_tau"],
                residual_heldout=opt["residual_heldout"],
                record_residual_heldout=opt["record_residual_heldout"],
                heldout_energy=opt["heldout_energy"], **extra,
            )
        if gm.U.shape != (4 * gm.n_points, gm.n_eta) or gm.mean.shape != (4 * gm.n_points,):
            raise DataError(f"{path}: inconsistent shapes U {gm.U.shape}, mean {gm.mean.shape} "
                            f"for n_points={gm.n_points}, n_eta={gm.n_eta}")
        return gm


class Records(np.ndarray):
    """(n_records, 4, n_points) mm array that remembers the step h of its files (``step_m``)
    and, read from the data layout's paths (measurements/<stretch_id>/tau_<tau>.csv), the
    stretch and tau of every record (``stretch_ids``, ``taus``)."""

    step_m: float | None = None
    skipped: list = []
    stretch_ids: list | None = None
    taus: np.ndarray | None = None

    def __array_finalize__(self, obj):
        self.step_m = getattr(obj, "step_m", None)
        self.skipped = getattr(obj, "skipped", [])
        self.stretch_ids = getattr(obj, "stretch_ids", None)
        self.taus = getattr(obj, "taus", None)


_DATABASE_FORMAT = "trackuq.global_model.database/1"


def _open_checked(path, what: str, fmt: str, need) -> h5py.File:
    """``path`` opened read-only, its format attribute ``fmt`` and datasets ``need`` checked;
    a foreign or incomplete file raises DataError naming the file and what is wrong."""
    try:
        f = h5py.File(path, "r", locking=False)
    except OSError as exc:
        raise DataError(f"{path}: cannot open as {what} ({exc})") from exc
    if f.attrs.get("format") != fmt:
        got = f.attrs.get("format")
        f.close()
        raise DataError(f"{path}: attribute 'format' is {got!r}, expected {fmt!r}")
    missing = [n for n in need if n not in f]
    if missing:
        f.close()
        raise DataError(f"{path}: missing dataset(s) {missing}")
    return f


def save_database(records: Records, path: str | os.PathLike) -> None:
    """Write the database read by :func:`read_database` to one HDF5 file, atomically: the
    records (float64, as read), h, the stretch and tau of every record and the files left out.

    The line's model and its calibration read this one file instead of every record file."""
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = _DATABASE_FORMAT
            f.attrs["units"] = "mm"
            f.attrs["step_m"] = np.nan if records.step_m is None else float(records.step_m)
            f.create_dataset("records", data=np.asarray(records, dtype=np.float64))
            if records.stretch_ids is not None:
                f.create_dataset("stretch_ids", data=np.array(records.stretch_ids,
                                                              dtype=h5py.string_dtype()))
                f.create_dataset("taus", data=np.asarray(records.taus, dtype=np.int64))
            skipped = np.array([[p, r] for p, r in records.skipped],
                               dtype=h5py.string_dtype()).reshape(-1, 2)
            f.create_dataset("skipped", data=skipped)


def load_database(path: str | os.PathLike) -> Records:
    """Read a database written by :func:`save_database`; the same Records that
    :func:`read_database` returned. A foreign or incomplete file raises DataError."""
    with _open_checked(path, "HDF5 global-model database", _DATABASE_FORMAT,
                       ("records", "skipped")) as f:
        rec = f["records"][...].view(Records)
        step = float(f.attrs["step_m"])
        rec.step_m = None if np.isnan(step) else step
        rec.skipped = [(p.decode(), r.decode()) for p, r in f["skipped"][...]]
        if "stretch_ids" in f:
            rec.stretch_ids = [s.decode() for s in f["stretch_ids"][...]]
            rec.taus = f["taus"][...].astype(np.int64)
    return rec


def _record_label(path: str) -> tuple[str, int] | None:
    m = TAU_FILE_PATTERN.fullmatch(Path(path).name)
    return (Path(path).parent.name, int(m.group(1))) if m else None


def read_database(paths) -> Records:
    """Read every inspection file of the database (all stretches, all inspections, Eq 4) through
    the data contract; all must share S and h (those of the first good file).

    A file that fails validation is left out of this line-level model and listed in
    ``records.skipped`` ((path, reason) pairs, reported in the model summary): one bad record
    must not stop every stretch, and its own stretch's jobs fail on it with the same message."""
    paths = [str(p) for p in paths]
    if not paths:
        raise DataError("global-model database: no measurement files given")
    out, step, skipped = read_records(paths, skip_bad=True)
    rec = out.view(Records)
    rec.step_m = step
    rec.skipped = skipped
    bad = {p for p, _ in skipped}
    labels = [_record_label(p) for p in paths if p not in bad]
    if all(lab is not None for lab in labels):
        rec.stretch_ids = [lab[0] for lab in labels]
        rec.taus = np.array([lab[1] for lab in labels], dtype=np.int64)
    return rec


def n_modes_for_energy(eigvals: np.ndarray, total: float, energy_fraction: float) -> int:
    """Smallest N with sum_{i<=N} lambda_i >= energy_fraction * total (eigvals descending)."""
    cum = np.cumsum(eigvals)
    n = int(np.searchsorted(cum, energy_fraction * total * (1 - 1e-12), side="left")) + 1
    return min(n, int(eigvals.size))


def _prepare(X: np.ndarray, per_channel_scaling: str, in_place: bool = False):
    """Centred (and scaled) (n_rec, 4 n_pts) matrix, its mean and per-entry scale;
    ``in_place``: X is a copy of the caller's own, centred where it lies."""
    n_rec, _, n_pts = X.shape
    X = X.reshape(n_rec, 4 * n_pts)  # channel-major, Eq 4 (a view: no copy)
    mean = X.mean(axis=0)
    if in_place:
        X -= mean
        Xc = X
    else:
        Xc = X - mean
    if per_channel_scaling == "rms":
        rms = np.sqrt((Xc.reshape(n_rec, 4, n_pts) ** 2).mean(axis=(0, 2)))
        if np.any(rms <= 0):
            raise DataError(f"records: channel(s) {[CHANNELS[k] for k in np.where(rms <= 0)[0]]} "
                            "are constant; cannot scale by RMS")
        scale = np.repeat(rms, n_pts)
        Xc /= scale
    else:
        scale = np.ones(4 * n_pts)
    return Xc, mean, scale


@dataclass
class _PCA:
    """Eigenpairs of the covariance of Xc, solved on the cheap side (snapshot PCA: the Gram
    matrix X_c X_c^T when n_records <= dimension, else the covariance X_c^T X_c)."""

    Xc: np.ndarray
    w: np.ndarray  # eigenvalues, descending
    V: np.ndarray
    gram: bool
    dof: int
    total: float  # trace of the covariance
    rank: int

    @classmethod
    def of(cls, Xc: np.ndarray) -> _PCA:
        n_rec, dim = Xc.shape
        dof = n_rec - 1
        total = float(np.einsum("ij,ij->", Xc, Xc)) / dof
        gram = n_rec <= dim
        M = Xc @ Xc.T if gram else Xc.T @ Xc
        M /= dof
        # M is exactly symmetric (BLAS syrk): its transpose, the same matrix in Fortran order,
        # is overwritten by LAPACK in place instead of copied (docs/validation.md, "Global
        # model memory")
        w, V = scipy.linalg.eigh(M.T, overwrite_a=True, check_finite=False)
        w, V = w[::-1], V[:, ::-1]
        # numerical rank: centring removes one dimension, round-off gives tiny/negative values
        rank = int(np.sum(w > w[0] * 1e-12)) if w[0] > 0 else 0
        return cls(Xc, w, V, gram, dof, total, rank)

    def modes(self, n: int) -> np.ndarray:
        """Orthonormal [U] of the first n modes (4 n_pts, n)."""
        if self.gram:  # u_i = X_c^T v_i / sqrt(dof lambda_i)
            U = self.Xc.T @ (self.V[:, :n] / np.sqrt(self.dof * self.w[:n]))
        else:
            U = self.V[:, :n].copy()
        # re-orthonormalise against round-off (QR keeps the column signs via the diagonal of R)
        Uq, R = np.linalg.qr(U)
        return Uq * np.sign(np.diag(R))[None, :]

    def coefficients(self, Y: np.ndarray, n: int) -> np.ndarray:
        """[U]^T y of the rows of Y (centred and scaled like Xc) on the first n modes."""
        if self.gram:
            return (Y @ self.Xc.T) @ (self.V[:, :n] / np.sqrt(self.dof * self.w[:n]))
        return Y @ self.V[:, :n]


def stretch_folds(groups, n_folds: int) -> np.ndarray:
    """Fold of every record: the distinct groups (stretch ids) in sorted order dealt round-robin
    to ``n_folds`` folds, so every inspection of a stretch is left out together and the folds
    spread along the line."""
    names = sorted(set(groups))
    fold_of = {g: i % n_folds for i, g in enumerate(names)}
    return np.array([fold_of[g] for g in groups], dtype=np.int64)


def heldout_pca(X: np.ndarray, groups, n_folds: int, per_channel_scaling: str,
                n_max: int | None = None, n_residual: int | None = None):
    """Leave-stretches-out PCA: for each fold, the model built without it (its own mean,
    scaling and modes) projects the records left out.

    Returns ``fold`` (n_rec,), ``energy`` (n_max,) the held-out captured energy fraction
    1 - sum ||x - P_N x||^2 / sum ||x||^2 (scaled units, against N = 1..n_max) and a function
    ``residuals(n)`` -> (per channel over the database (4,), per record (n_rec, 4)) of the model
    with n modes, both relative and in mm like :attr:`GlobalModel.residual`.

    One fold's model is held in memory at a time (a fold's centred records and eigenvectors
    are as large as the database): the residuals of ``n_residual`` modes, when given, are
    computed in the same pass; those of another n refit the folds."""
    n_rec, _, n_pts = X.shape
    fold = stretch_folds(groups, n_folds)
    if len(set(fold)) < 2:
        raise DataError(f"held-out PCA: {len(set(groups))} stretch(es) cannot make "
                        f"{n_folds} folds (setting heldout_folds)")

    def fold_models():
        for f in range(n_folds):
            test = np.flatnonzero(fold == f)
            if test.size == 0:
                continue
            Xc, mean, scale = _prepare(X[np.flatnonzero(fold != f)], per_channel_scaling,
                                       in_place=True)  # the indexing made a copy
            Y = (X[test].reshape(test.size, -1) - mean) / scale
            pca = _PCA.of(Xc)
            del Xc
            yield test, pca, Y, scale
            del pca, Y  # before the next fold is made

    def fold_residuals(test, pca, Y, scale, n, acc):
        """Add the fold's squared residuals and norms (mm) to ``acc``: per record (n_rec, 4)
        and summed over the database (4,), fold after fold."""
        per_record, num, den = acc
        U = pca.modes(n)
        diff = (Y - (Y @ U) @ U.T) * scale
        ymm = Y * scale
        for k in range(4):
            sl = slice(k * n_pts, (k + 1) * n_pts)
            dk = np.sum(diff[:, sl] ** 2, axis=1)
            yk = np.sum(ymm[:, sl] ** 2, axis=1)
            per_record[test, k] = np.sqrt(np.divide(dk, yk, out=np.zeros_like(dk),
                                                    where=yk > 0))
            num[k] += dk.sum()
            den[k] += yk.sum()

    def new_acc():
        return np.zeros((n_rec, 4)), np.zeros(4), np.zeros(4)

    def combine(acc):
        per_record, num, den = acc
        return np.sqrt(np.divide(num, den, out=np.zeros(4), where=den > 0)), per_record

    coefs, norms, ranks = [], [], []
    acc0 = new_acc()
    for test, pca, Y, scale in fold_models():
        ranks.append(pca.rank)
        coefs.append(pca.coefficients(Y, pca.rank if n_max is None else min(n_max, pca.rank)))
        norms.append(float(np.einsum("ij,ij->", Y, Y)))
        if n_residual is not None:
            fold_residuals(test, pca, Y, scale, n_residual, acc0)
        del pca, Y
    top = min(ranks)
    n_max = top if n_max is None else min(int(n_max), top)
    lost = np.zeros(n_max)
    for c, y2 in zip(coefs, norms):
        lost += y2 - np.cumsum(np.einsum("ij,ij->j", c[:, :n_max], c[:, :n_max]))
    energy = 1.0 - lost / sum(norms)
    del coefs

    def residuals(n: int):
        if n == n_residual:
            return combine(acc0)
        acc = new_acc()
        for test, pca, Y, scale in fold_models():
            fold_residuals(test, pca, Y, scale, n, acc)
        return combine(acc)

    return fold, energy, residuals


def _checked_records(records, energy_fraction: float, per_channel_scaling: str,
                     n_eta_rule: str, heldout_folds: int) -> np.ndarray:
    """The records as float64 (n_records, 4, n_points), the settings checked."""
    X = np.asarray(records, dtype=np.float64)
    if X.ndim != 3 or X.shape[1] != 4:
        raise DataError(f"records: expected shape (n_records, 4, n_points), got {X.shape}")
    if X.shape[0] < 3:
        raise DataError(f"records: need at least 3 records for a PCA, got {X.shape[0]}")
    if not np.all(np.isfinite(X)):
        bad = np.argwhere(~np.isfinite(X))[0]
        raise DataError(f"records: non-finite value at record {bad[0]}, channel "
                        f"{CHANNELS[bad[1]]}, point {bad[2]}")
    if not 0.0 < energy_fraction <= 1.0:
        raise ValueError(f"energy_fraction must be in (0, 1], got {energy_fraction}")
    if per_channel_scaling not in SCALINGS:
        raise ValueError(f"per_channel_scaling must be one of {SCALINGS}, got "
                         f"{per_channel_scaling!r}")
    if n_eta_rule not in N_ETA_RULES:
        raise ValueError(f"n_eta_rule must be one of {N_ETA_RULES}, got {n_eta_rule!r}")
    if n_eta_rule == "heldout" and heldout_folds < 2:
        raise DataError("global_model: n_eta_rule heldout needs heldout_folds >= 2")
    return X


def _in_sample(Xc: np.ndarray, pca: _PCA, n_eta: int, scale: np.ndarray, n_pts: int):
    """The model of n_eta modes on its own database: U, lambda, eta_db (Eq 15 applied to the
    database), the relative residual per channel and E{||X^k||} (Eq 12), in mm."""
    lam, U = pca.w[:n_eta].copy(), pca.modes(n_eta)
    eta_db = (Xc @ U) / np.sqrt(lam)[None, :]
    resid = np.empty(4)
    norm_mean = np.empty(4)
    Qs = U * np.sqrt(lam)[None, :]
    for k in range(4):
        sl = slice(k * n_pts, (k + 1) * n_pts)
        recon = eta_db @ Qs[sl].T  # (n_rec, n_pts) scaled units
        sk = scale[sl][None, :]
        diff = (Xc[:, sl] - recon) * sk
        den = float(np.sum((Xc[:, sl] * sk) ** 2))
        resid[k] = np.sqrt(float(np.sum(diff**2)) / den) if den > 0 else 0.0
        norm_mean[k] = float(np.mean(np.linalg.norm(recon * sk, axis=1)))
    return U, lam, eta_db, resid, norm_mean


def build_global_model(
    records: np.ndarray,
    energy_fraction: float,
    max_modes: int | None = None,
    per_channel_scaling: str = "none",
    step_m: float | None = None,
    heldout_folds: int = 0,
    n_eta_rule: str = "energy",
) -> GlobalModel:
    """PCA global model (Eqs 3-7) from ``records`` (n_records, 4, n_points) in mm.

    The covariance eigenproblem is solved on the cheap side (:class:`_PCA`). With
    ``n_eta_rule="energy"`` N_eta is the smallest number of modes whose eigenvalues hold
    ``energy_fraction`` of the trace of the covariance (the total variance, not only of the
    computed modes); with ``"heldout"`` the smallest N whose held-out captured energy reaches
    ``energy_fraction`` of the held-out energy of the largest model (in-sample energy keeps
    growing with N by fitting each stretch's own pattern; the held-out energy levels off).
    Either is capped by ``max_modes`` and by the numerical rank. ``step_m`` defaults to
    ``records.step_m`` (see :func:`read_database`), else 1.

    The stored ``residual[k]`` is sqrt(sum ||x^k - x^k_proj||^2 / sum ||x^k - mean^k||^2) over the
    database (relative energy left out of the model per channel); with ``heldout_folds`` >= 2
    the same for records projected on models built without their stretch
    (``residual_heldout``, per record ``record_residual_heldout``; folds of stretches from
    ``records.stretch_ids``, else one record per group). ``norm_mean[k]`` is E{||X^k||} of
    Eq 12 estimated with the generator of the model (the mean over eta_db of ||[Q^k] eta||).
    """
    if step_m is None:
        step_m = getattr(records, "step_m", None) or 1.0
    stretch_ids = getattr(records, "stretch_ids", None)
    taus = getattr(records, "taus", None)
    X = _checked_records(records, energy_fraction, per_channel_scaling, n_eta_rule,
                         heldout_folds)
    n_rec, _, n_pts = X.shape
    Xc, mean, scale = _prepare(X, per_channel_scaling)
    pca = _PCA.of(Xc)
    if pca.rank == 0:
        raise DataError("records: all records are identical; the covariance is zero")

    def capped(n: int) -> int:
        return min(n if max_modes is None else min(n, int(max_modes)), pca.rank)

    # the modes and the in-sample part first where N_eta allows it, so that the database's
    # centred copy and full eigenvectors are freed before the held-out folds (each as large)
    heldout, fit = None, None
    total = float(np.einsum("ij,ij->", Xc, Xc)) / (n_rec - 1)
    if n_eta_rule == "energy":
        n_eta = capped(n_modes_for_energy(pca.w[:pca.rank], pca.total, energy_fraction))
        fit = _in_sample(Xc, pca, n_eta, scale, n_pts)
        del pca, Xc
    if heldout_folds >= 2:
        groups = stretch_ids if stretch_ids is not None else list(range(n_rec))
        heldout = heldout_pca(X, groups, heldout_folds, per_channel_scaling,
                              n_residual=n_eta if fit is not None else None)
    if fit is None:  # n_eta_rule "heldout": from the held-out energy curve
        energy = heldout[1]
        n_eta = capped(int(np.searchsorted(energy, energy_fraction * energy[-1]
                                           * (1 - 1e-12))) + 1)
        fit = _in_sample(Xc, pca, n_eta, scale, n_pts)
        del pca, Xc
    U, lam, eta_db, resid, norm_mean = fit
    gm = GlobalModel(
        mean=mean, U=U, lam=lam, eta_db=eta_db, norm_mean=norm_mean, residual=resid,
        n_points=int(n_pts), step_m=float(step_m), energy_fraction=float(energy_fraction),
        energy_captured=float(lam.sum() / total), scaling=per_channel_scaling, scale=scale,
        record_stretch=list(stretch_ids) if stretch_ids is not None else None,
        record_tau=None if taus is None else np.asarray(taus, dtype=np.int64),
        n_eta_rule=n_eta_rule,
    )
    if heldout is not None:
        gm.residual_heldout, gm.record_residual_heldout = heldout[2](n_eta)
        gm.heldout_energy = heldout[1]
        gm.heldout_folds = int(heldout_folds)
    return gm


def projection_residual_table(gm: GlobalModel, projections: list[dict]):
    """One row per inspection of a stretch: ``tau``, ``in_database``, ``residual_<channel>``
    (projection on the line's model, Eq 15) and ``heldout_residual_<channel>`` (on the model
    built without the stretch's fold; for a record outside the database, its own projection,
    already held out). ``projections``: the inspections' projection records (stretch_id, tau,
    residual per channel)."""
    rows = []
    for p in projections:
        row = {"tau": int(p["tau"])}
        i = gm.record_index(p["stretch_id"], p["tau"])
        row["in_database"] = i is not None
        for k, name in enumerate(gm.channels):
            own = float(p["residual"][name])
            row[f"residual_{name}"] = own
            if i is None:
                row[f"heldout_residual_{name}"] = own
            elif gm.record_residual_heldout is not None:
                row[f"heldout_residual_{name}"] = float(gm.record_residual_heldout[i, k])
            else:
                row[f"heldout_residual_{name}"] = float("nan")
        rows.append(row)
    return pd.DataFrame(rows).sort_values("tau").reset_index(drop=True)
