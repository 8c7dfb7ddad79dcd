"""The result of one closed-loop run: named signals sampled at the control instants, and metadata.

Signals (``n`` samples, ``t_k = t0 + k control_dt``; arrays of shape (n, 4) in joint order
q1, q2, d3, q4): ``q, qd`` (true plant state), ``q_ref, qd_ref, qdd_ref``, ``u`` (applied torque,
held until the next sample), ``s`` (sliding variable, NaN for laws without one), ``k``
(proportional reaching gain in use, e.g. the fuzzy ``k_fuz``); derived ``e = q_ref - q``, ``ed``,
``V = s^2 / 2``. If the run diverged, the arrays stop at the last good sample and ``status`` says
why and when.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scara_control.model.params import JOINT_NAMES

__all__ = ["Result", "SIGNALS"]

SIGNALS = ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "u", "s", "k")


@dataclass(frozen=True)
class Result:
    """One simulation run. ``meta`` holds the conditions (controller, plant, dt, control_dt, ...).

    Use :meth:`plot` for figures, :func:`scara_control.metrics.compute_metrics` (or
    :meth:`metrics`) for numbers, :meth:`to_dataframe` / :meth:`save` for data.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    u: np.ndarray
    s: np.ndarray
    k: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ derived signals
    @property
    def e(self) -> np.ndarray:
        """Position error ``q_ref - q`` (eq. 4.1)."""
        return self.q_ref - self.q

    @property
    def ed(self) -> np.ndarray:
        """Velocity error ``qd_ref - qd``."""
        return self.qd_ref - self.qd

    @property
    def V(self) -> np.ndarray:
        """Lyapunov function ``s^2 / 2`` per joint (eq. 4.14)."""
        return 0.5 * self.s**2

    @property
    def ok(self) -> bool:
        """True if the run completed without divergence."""
        return self.meta.get("status", "ok") == "ok"

    @property
    def status(self) -> str:
        return str(self.meta.get("status", "ok"))

    @property
    def dt(self) -> float:
        return float(self.meta["dt"])

    @property
    def control_dt(self) -> float:
        return float(self.meta["control_dt"])

    @property
    def label(self) -> str:
        return str(self.meta.get("label") or self.meta.get("controller", "run"))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    # ------------------------------------------------------------------ analysis (delegated)
    def metrics(self, options: Any = None):  # noqa: ANN201 - see scara_control.metrics
        """Shortcut for :func:`scara_control.metrics.compute_metrics(self, options)`."""
        from scara_control.metrics import compute_metrics

        return compute_metrics(self, options)

    def plot(self, kind: str = "overview", *, others: Any = (), **options: Any):  # noqa: ANN201 - figures
        """Figures of this run (``matplotlib.figure.Figure``; never shown). See
        :func:`scara_control.analysis.plots.plot_result` for the kinds; ``kind="compare"``
        overlays this run and the results ``others`` (:func:`~scara_control.analysis.plots.compare`,
        e.g. ``signal="u"``)."""
        from scara_control.analysis import plots

        if kind == "compare":
            return plots.compare([self, *others], **options)
        if others:
            raise ValueError(f"others is for kind='compare', not {kind!r}")
        return plots.plot_result(self, kind, **options)

    # ------------------------------------------------------------------ data
    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns: ``t``, then e.g. ``q.q1``, ``u.d3``, ``e.q4`` ..."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for name in (*SIGNALS, "e", "ed"):
            arr = getattr(self, name)
            for j, jn in enumerate(JOINT_NAMES):
                cols[f"{name}.{jn}"] = arr[:, j]
        return cols

    def to_dataframe(self):  # noqa: ANN201 - pandas optional
        """A pandas DataFrame of :meth:`columns` (needs ``pip install scara-control[io]``);
        ``df.attrs`` holds the metadata."""
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - depends on the environment
            raise ValueError("to_dataframe needs pandas: pip install 'scara-control[io]'") from None
        df = pd.DataFrame(self.columns())
        df.attrs.update(self.meta)
        return df

    def save(self, path: str | Path) -> Path:
        """Write the run to ``.npz`` (always available) or ``.parquet`` (needs pyarrow); the
        metadata is stored with it. Returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = json.dumps(self.meta, default=_json_default, sort_keys=True)
        if path.suffix == ".npz":
            _write_npz(path, {"meta": np.array(meta), **{n: getattr(self, n) for n in ("t", *SIGNALS)}})
        elif path.suffix == ".parquet":
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:  # pragma: no cover
                raise ValueError("saving Parquet needs pyarrow: pip install 'scara-control[io]'") from None
            cols = {"t": self.t}
            for name in SIGNALS:
                for j, jn in enumerate(JOINT_NAMES):
                    cols[f"{name}.{jn}"] = getattr(self, name)[:, j]
            table = pa.table(cols).replace_schema_metadata({"scara_control.meta": meta})
            pq.write_table(table, path)
        else:
            raise ValueError(f"unsupported result format {path.suffix!r}: use .npz or .parquet")
        return path

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a run written by :meth:`save`. A file that is not one (truncated, another format,
        missing signals) raises ``ValueError`` naming the file."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"no result file at {path}")
        if path.suffix == ".npz":
            import zipfile
            import zlib

            if not zipfile.is_zipfile(path):
                raise _not_a_result(path, "not a .npz archive, or truncated")
            try:
                with np.load(path, allow_pickle=False) as z:
                    missing = [n for n in ("t", *SIGNALS, "meta") if n not in z.files]
                    if missing:
                        raise _not_a_result(path, f"it has no {', '.join(missing)}")
                    arrays = {n: z[n] for n in ("t", *SIGNALS)}
                    meta = json.loads(str(z["meta"]))
            except json.JSONDecodeError:
                raise _not_a_result(path, "its metadata is not JSON") from None
            except ValueError:
                raise
            except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
                raise _not_a_result(path, str(exc)) from None
            return cls._checked(path, arrays, meta)
        if path.suffix == ".parquet":
            try:
                import pyarrow.parquet as pq
            except ImportError:  # pragma: no cover
                raise ValueError("reading Parquet needs pyarrow: pip install 'scara-control[io]'") from None
            try:
                table = pq.read_table(path)
            except (ValueError, OSError) as exc:  # pyarrow's ArrowInvalid / ArrowIOError
                raise _not_a_result(path, str(exc)) from None
            raw = (table.schema.metadata or {}).get(b"scara_control.meta")
            if raw is None:
                raise _not_a_result(path, "no metadata")
            data = table.to_pydict()
            try:
                arrays = {"t": np.asarray(data["t"])}
                for name in SIGNALS:
                    arrays[name] = np.column_stack([np.asarray(data[f"{name}.{jn}"]) for jn in JOINT_NAMES])
            except KeyError as exc:
                raise _not_a_result(path, f"no column {exc}") from None
            return cls._checked(path, arrays, json.loads(raw))
        raise ValueError(f"unsupported result format {path.suffix!r}: use .npz or .parquet")

    @classmethod
    def _checked(cls, path: Path, arrays: dict[str, np.ndarray], meta: Any) -> Result:
        """A loaded run, its shapes checked: ``t`` (n,), every signal (n, 4) of floats."""
        n = arrays["t"].shape[0] if arrays["t"].ndim == 1 else -1
        for name, a in arrays.items():
            want = (n,) if name == "t" else (n, 4)
            if n < 0 or a.shape != want or a.dtype.kind not in "fi":
                raise _not_a_result(path, f"{name} has shape {a.shape} and dtype {a.dtype}, expected "
                                          f"{want if n >= 0 else '(n,)'} numbers")
        if not isinstance(meta, dict):
            raise _not_a_result(path, "its metadata is not a table")
        return cls(**arrays, meta=meta)


def _not_a_result(path: Path, why: str) -> ValueError:
    return ValueError(f"{path} is not a scara-control result file ({why})")


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` with the fastest deflate level (3x faster, files ~10 % larger);
    readable by ``np.load``."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, arr in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(arr), allow_pickle=False)


def _json_default(obj: object) -> object:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, tuple):
        return list(obj)
    return str(obj)
