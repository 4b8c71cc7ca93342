"""Reading and writing frequency responses: CSV, NPZ and MATLAB ``.mat``.

CSV is the exchange format::

    # f1_hz = 50
    # kind = admittance
    freq_hz,y11_re,y11_im,y12_re,y12_im,y21_re,y21_im,y22_re,y22_im
    -1000,...

(``z11_re, ...`` for impedances). Comment lines ``# key = value`` before the header carry the
metadata. A ``# frame = msd|dq|dq-lag|pn`` line (NPZ/MAT: a ``frame`` scalar) names the frame
the file is written in (:mod:`apsam.frames`; ``msd`` when absent): readers always return the
MSD, writers write the frame asked for. Loading never executes anything from a file: NPZ is
read with ``allow_pickle=False`` and no pickles are used anywhere.

Optional columns ``u11, u12, u21, u22`` (after the data columns) carry the per-point rms
relative error of each entry (:attr:`apsam.response.FrequencyResponse.uncertainty`; NPZ/MAT: an
``uncertainty`` array, shape (n, 2, 2)); files without them read as before. Written in another
frame, the errors are converted with the data: a frame change mixes entries, and the entries'
absolute errors (``u |M|``, taken independent) are propagated in quadrature
(:mod:`.frame_uncertainty`, re-exported here). The CSV's text layout (columns, metadata
lines, parsing): :mod:`.native_csv`.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from .. import frames
from ..errors import InputError
from ..response import FrequencyResponse
from .frame_uncertainty import uncertainty_from_msd, uncertainty_into_msd
from .native_csv import (
    U_COLUMNS,
    _check_kind,
    _check_meta_key,
    _check_no_duplicate_rows,
    _csv_columns_of,
    _csv_lines,
    _csv_text,
    _csv_values,
    _meta_text,
    csv_columns,
)

# uncertainty_into_msd, uncertainty_from_msd, U_COLUMNS and csv_columns stay importable from
# here (re-exported): they were defined in this module before the split


def _f1_from(meta: dict, f1_hz: float | None, where: str) -> float:
    if f1_hz is not None:
        return float(f1_hz)
    if "f1_hz" not in meta:
        raise InputError(f"{where}: no fundamental frequency (add '# f1_hz = 50' or pass --f1)")
    try:
        return float(meta.pop("f1_hz"))
    except (TypeError, ValueError):
        raise InputError(f"{where}: f1_hz is not a number") from None


def _frame_from(meta: dict, frame: str | None, where: str) -> str:
    """The file's frame (its ``frame`` entry, popped from ``meta``), checked against the
    caller's ``frame``; ``msd`` when neither says."""
    declared = meta.pop("frame", None)
    if declared is not None:
        declared = frames.check_frame(str(declared), f"{where}: frame")
    if frame is not None:
        frames.check_frame(frame)
        if declared is not None and declared != frame:
            raise InputError(f"{where}: the file says frame {declared}, but --frame {frame}")
    return frame or declared or "msd"


def _into_msd(freq, matrix, frame: str, f1: float, meta: dict, where: str):
    if frame == "msd":
        return freq, matrix
    f, m = frames.to_msd(freq, matrix, frame, f1)
    if f.size == 0:
        raise InputError(f"{where}: no MSD frequency has its {frame} partners in the file")
    meta["input_frame"] = frame
    return f, m


def read_csv(path, *, f1_hz: float | None = None, frame: str | None = None
             ) -> FrequencyResponse:
    """Read a response from our CSV format.

    Parameters
    ----------
    path : path-like
        The file.
    f1_hz : float, optional
        Fundamental frequency in Hz; overrides a ``# f1_hz`` line. One of the two must exist.
    frame : {"msd", "dq", "dq-lag", "pn"}, optional
        The frame of the data when the file has no ``# frame`` line (they must agree when
        both exist); the result is converted to the MSD.

    Raises
    ------
    InputError
        Naming the file, line and column of the first problem.
    """
    path = Path(path)
    where = str(path)
    meta, header, rows = _csv_lines(_csv_text(path), where)
    kind, wanted, index = _csv_columns_of(header, meta, where)
    if not rows:
        raise InputError(f"{where}: no data rows")
    values = _csv_values(rows, len(header[1]), wanted, index, where)
    u = None
    if len(wanted) > 9:
        u = values[:, 9:].reshape(-1, 2, 2)
        bad = np.argwhere(u < 0)
        if bad.size:
            r, c = bad[0][0], 2 * bad[0][1] + bad[0][2]
            raise InputError(f"{where}, line {rows[r][0]}, column {U_COLUMNS[c]}: a relative "
                             "error cannot be negative")
        values = values[:, :9]
    f1 = _f1_from(meta, f1_hz, where)
    frame = _frame_from(meta, frame, where)
    # assign the parts (not re + 1j * im, which turns an imaginary -0.0 into +0.0)
    matrix = np.empty((len(rows), 4), dtype=complex)
    matrix.real = values[:, 1::2]
    matrix.imag = values[:, 2::2]
    matrix = matrix.reshape(-1, 2, 2)
    freq = values[:, 0]
    _check_no_duplicate_rows(freq, rows, where)
    if u is not None and frame != "msd":
        u = uncertainty_into_msd(freq, matrix, u, frame, f1)
    freq, matrix = _into_msd(freq, matrix, frame, f1, meta, where)
    meta.setdefault("source_file", str(path))
    try:
        return FrequencyResponse(freq, matrix, f1_hz=f1, kind=kind, meta=meta, uncertainty=u)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _first_duplicate(freq: np.ndarray):
    s = np.sort(freq)
    d = np.flatnonzero(np.diff(s) == 0)
    return float(s[d[0]]) if d.size else None


def _refuse_overwrite(path: Path, overwrite: bool):
    if path.exists() and not overwrite:
        raise InputError(f"{path}: file exists (refusing to overwrite it)")


def _in_frame(response: FrequencyResponse, frame: str):
    """(freq, matrix) of ``response`` in ``frame`` (:func:`apsam.frames.from_msd`)."""
    f, m = frames.from_msd(response.freq_hz, response.matrix, frames.check_frame(frame),
                           response.f1_hz)
    if f.size == 0:
        raise InputError(f"no frequency of these data has its {frame} partners; nothing to "
                         "write")
    return f, m


def write_csv(response: FrequencyResponse, path, *, overwrite: bool = False,
              frame: str = "msd") -> Path:
    """Write ``response`` as CSV, metadata as ``# key = value`` lines.

    Values are written with 17 significant digits, so a read returns the same numbers; a
    per-point uncertainty adds the columns ``u11, u12, u21, u22`` (module docstring).
    ``frame`` (default ``msd``) is the frame written (a ``# frame`` line says which; for dq
    frames ``freq_hz`` is the dq frequency, for pn the injection frequency).
    """
    path = Path(path)
    _refuse_overwrite(path, overwrite)
    freq, matrix = _in_frame(response, frame)
    lines = [f"# f1_hz = {response.f1_hz!r}", f"# kind = {response.kind}",
             f"# frame = {frame}"]
    for key, value in response.meta.items():
        if key in ("f1_hz", "kind", "frame"):
            continue
        lines.append(f"# {_check_meta_key(key, str(path))} = {_meta_text(value)}")
    has_u = response.uncertainty is not None
    lines.append(",".join(csv_columns(response.kind) + (list(U_COLUMNS) if has_u else [])))
    m = matrix.reshape(-1, 4)
    body = np.empty((freq.size, 13 if has_u else 9))
    body[:, 0] = freq
    body[:, 1:9:2] = m.real
    body[:, 2:9:2] = m.imag
    if has_u:
        u = response.uncertainty if frame == "msd" else uncertainty_from_msd(response, frame)
        body[:, 9:] = u.reshape(-1, 4)
    for row in body:
        lines.append(",".join(repr(float(v)) for v in row))
    _atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def _atomic_write_text(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_npz(response: FrequencyResponse, path, *, overwrite: bool = False,
              frame: str = "msd") -> Path:
    """Write ``freq_hz``, ``matrix``, ``f1_hz``, ``kind``, ``frame`` and ``meta`` (a JSON
    string); ``frame`` as in :func:`write_csv`."""
    path = Path(path)
    _refuse_overwrite(path, overwrite)
    freq, matrix = _in_frame(response, frame)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(
        tmp,
        freq_hz=freq,
        matrix=matrix,
        f1_hz=np.float64(response.f1_hz),
        kind=np.str_(response.kind),
        frame=np.str_(frame),
        meta=np.str_(json.dumps(dict(response.meta))),
        **_uncertainty_array(response, frame),
    )
    os.replace(tmp, path)
    return path


def _uncertainty_array(response: FrequencyResponse, frame: str) -> dict:
    """``{"uncertainty": (n, 2, 2)}`` in ``frame`` when the response has one, else ``{}``."""
    if response.uncertainty is None:
        return {}
    u = response.uncertainty if frame == "msd" else uncertainty_from_msd(response, frame)
    return {"uncertainty": np.asarray(u, dtype=float)}


def _scalar(arrays, name, where):
    if name not in arrays:
        raise InputError(f"{where}: missing array '{name}'")
    a = np.asarray(arrays[name]).squeeze()
    if a.ndim != 0 and a.size != 1:
        raise InputError(f"{where}: '{name}' must be a scalar")
    return a.reshape(()).item() if a.ndim == 0 else a.reshape(-1)[0].item()


def _from_arrays(arrays, where: str, f1_hz: float | None,
                 frame: str | None = None) -> FrequencyResponse:
    for name in ("freq_hz", "matrix"):
        if name not in arrays:
            raise InputError(f"{where}: missing array '{name}'")
    freq = np.asarray(arrays["freq_hz"], dtype=float).reshape(-1)
    matrix = np.asarray(arrays["matrix"])
    if matrix.ndim == 2 and matrix.shape == (freq.size * 2, 2):
        matrix = matrix.reshape(-1, 2, 2)
    if not np.issubdtype(matrix.dtype, np.number):
        raise InputError(f"{where}: 'matrix' is not numeric")
    meta = {}
    if "meta" in arrays:
        try:
            meta = json.loads(str(_scalar(arrays, "meta", where)))
        except ValueError:
            raise InputError(f"{where}: 'meta' is not a JSON string") from None
    kind = _check_kind(str(_scalar(arrays, "kind", where)), where) if "kind" in arrays else None
    if kind is None:
        raise InputError(f"{where}: missing 'kind' (admittance or impedance)")
    if f1_hz is None and "f1_hz" in arrays:
        f1_hz = float(_scalar(arrays, "f1_hz", where))
    if f1_hz is None:
        raise InputError(f"{where}: no fundamental frequency 'f1_hz' (pass --f1)")
    dup = _first_duplicate(freq)
    if dup is not None:
        raise InputError(f"{where}: duplicate frequency {dup:g} Hz")
    meta.pop("frame", None)
    if "frame" in arrays:
        meta["frame"] = str(_scalar(arrays, "frame", where))
    frame = _frame_from(meta, frame, where)
    u = None
    if "uncertainty" in arrays:
        u = np.asarray(arrays["uncertainty"])
        if not np.issubdtype(u.dtype, np.number) or np.iscomplexobj(u):
            raise InputError(f"{where}: 'uncertainty' is not a real numeric array")
        if u.shape != (freq.size, 2, 2):
            raise InputError(f"{where}: 'uncertainty' must have shape ({freq.size}, 2, 2), "
                             f"got {u.shape}")
        if not (np.isfinite(u).all() and (u >= 0).all()):
            raise InputError(f"{where}: 'uncertainty' has a negative or non-finite value")
        u = u.astype(float)
    if matrix.ndim == 3 and matrix.shape[1:] == (2, 2) and matrix.shape[0] == freq.size:
        if u is not None and frame != "msd":
            u = uncertainty_into_msd(freq, matrix, u, frame, float(f1_hz))
        freq, matrix = _into_msd(freq, matrix, frame, float(f1_hz), meta, where)
    meta.setdefault("source_file", where)
    try:
        return FrequencyResponse(freq, matrix, f1_hz=f1_hz, kind=kind, meta=meta,
                                 uncertainty=u)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def read_npz(path, *, f1_hz: float | None = None, frame: str | None = None
             ) -> FrequencyResponse:
    """Read an NPZ written by :func:`write_npz` (or any with the same names); no pickles."""
    where = str(path)
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{where}: not a readable NPZ file without pickles ({exc})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        # a bare .npy array saved under an .npz name
        raise InputError(f"{where}: not an NPZ archive (a single array, no named arrays)")
    try:
        with data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        # object (pickled) members are refused here, by allow_pickle=False, unexecuted
        raise InputError(f"{where}: not a readable NPZ file without pickles ({exc})") from None
    return _from_arrays(arrays, where, f1_hz, frame)


def write_mat(response: FrequencyResponse, path, *, overwrite: bool = False,
              frame: str = "msd") -> Path:
    """Write a MATLAB ``.mat`` file with the NPZ names."""
    from scipy.io import savemat

    path = Path(path)
    _refuse_overwrite(path, overwrite)
    freq, matrix = _in_frame(response, frame)
    savemat(
        path,
        {
            "freq_hz": freq.reshape(-1, 1),
            "matrix": matrix,
            "f1_hz": float(response.f1_hz),
            "kind": response.kind,
            "frame": frame,
            "meta": json.dumps(dict(response.meta)),
            **_uncertainty_array(response, frame),
        },
    )
    return path


def read_mat(path, *, f1_hz: float | None = None, frame: str | None = None
             ) -> FrequencyResponse:
    """Read a MATLAB ``.mat`` file with the NPZ names (``freq_hz``, ``matrix``, ...)."""
    from scipy.io import loadmat

    where = str(path)
    if not Path(path).is_file():
        raise InputError(f"{where}: no such file")
    try:
        data = loadmat(path, appendmat=False)
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except Exception as exc:  # scipy raises several types for a bad file
        raise InputError(f"{where}: not a readable .mat file ({exc})") from None
    arrays = {k: v for k, v in data.items() if not k.startswith("__")}
    for key in ("matrix", "uncertainty"):
        if key in arrays:
            m = np.asarray(arrays[key])
            if m.ndim == 2 and m.shape == (2, 2):
                m = m.reshape(1, 2, 2)
            arrays[key] = m
    return _from_arrays(arrays, where, f1_hz, frame)


def read_response(path, *, f1_hz: float | None = None, frame: str | None = None
                  ) -> FrequencyResponse:
    """Read a response from CSV, NPZ or MAT, chosen by the file's extension, into the MSD
    (``frame``: see :func:`read_csv`). Other tools' formats: :mod:`apsam.formats.detect`."""
    path = Path(path)
    ext = path.suffix.lower()
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if ext == ".csv":
        return read_csv(path, f1_hz=f1_hz, frame=frame)
    if ext == ".npz":
        return read_npz(path, f1_hz=f1_hz, frame=frame)
    if ext == ".mat":
        return read_mat(path, f1_hz=f1_hz, frame=frame)
    raise InputError(f"{path}: unknown extension '{ext}' (use .csv, .npz or .mat)")


def write_response(response: FrequencyResponse, path, *, overwrite: bool = False,
                   frame: str = "msd") -> Path:
    """Write ``response`` to CSV, NPZ or MAT, chosen by the file's extension, in ``frame``."""
    path = Path(path)
    ext = path.suffix.lower()
    writers = {".csv": write_csv, ".npz": write_npz, ".mat": write_mat}
    if ext not in writers:
        raise InputError(f"{path}: unknown extension '{ext}' (use .csv, .npz or .mat)")
    return writers[ext](response, path, overwrite=overwrite, frame=frame)
