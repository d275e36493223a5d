"""WebPlotDigitizer exports: the JSON project (version 4) and the CSV exports.

JSON: ``axesColl`` holds the axes, an ``XYAxes`` calibrated by four points (two on the X
axis with data values ``dx``, two on the Y axis with ``dy``; values stored as strings; log10
axes flagged ``isLogX``/``isLogY``). ``datasetColl`` holds one dataset per curve: ``data``
points with pixel ``x, y`` and the ``value`` [X, Y] WebPlotDigitizer computed. We recompute
every value from the pixels and the calibration and report the points that disagree.

The pixel -> data map is affine: ``A = D P^-1`` with ``D = diag(x1 - x2, y3 - y4)`` (data
differences along the two axes, log10 where the axis is logarithmic) and ``P`` the matrix of
pixel differences ``[[px1 - px2, px3 - px4], [py1 - py2, py3 - py4]]``; the offset puts point
1 at x1 and point 3 at y3.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hp115id.errors import InputFileError
from hp115id.records.readers import RawChannel, RawChannels, resolve, to_si
from hp115id.records.units import split_header
from hp115id.records.validate import is_number, read_text

#: Relative disagreement (of the axis span) above which a stored value is reported.
VALUE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class XYCalibration:
    """Affine pixel -> data map of a WebPlotDigitizer XY axis."""

    A: np.ndarray
    c: np.ndarray
    log_x: bool
    log_y: bool
    span: tuple[float, float]

    def to_data(self, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = self.A[0, 0] * px + self.A[0, 1] * py + self.c[0]
        y = self.A[1, 0] * px + self.A[1, 1] * py + self.c[1]
        return (10**x if self.log_x else x), (10**y if self.log_y else y)


def _number(value: Any, where: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputFileError(f"{where}: calibration value {value!r} is not a number") from None
    if not math.isfinite(out):
        raise InputFileError(f"{where}: calibration value {value!r} is not finite")
    return out


def calibrate(axes: dict[str, Any], where: str) -> XYCalibration:
    """The calibration of one ``XYAxes`` entry; clear errors for bad calibration points."""
    if axes.get("type") != "XYAxes":
        raise InputFileError(f"{where}: axes type {axes.get('type')!r}; only XYAxes (time on "
                             "X) is supported")
    points = axes.get("calibrationPoints") or []
    if len(points) != 4:
        raise InputFileError(f"{where}: XY axes need 4 calibration points, found {len(points)}")
    try:
        px = [float(p["px"]) for p in points]
        py = [float(p["py"]) for p in points]
    except (KeyError, TypeError, ValueError):
        raise InputFileError(f"{where}: calibration points need numeric px and py") from None
    x1 = _number(points[0].get("dx"), f"{where}, calibration point 1")
    x2 = _number(points[1].get("dx"), f"{where}, calibration point 2")
    y3 = _number(points[2].get("dy"), f"{where}, calibration point 3")
    y4 = _number(points[3].get("dy"), f"{where}, calibration point 4")
    log_x, log_y = bool(axes.get("isLogX")), bool(axes.get("isLogY"))
    if (log_x and min(x1, x2) <= 0) or (log_y and min(y3, y4) <= 0):
        raise InputFileError(f"{where}: a log axis needs positive calibration values")
    if log_x:
        x1, x2 = math.log10(x1), math.log10(x2)
    if log_y:
        y3, y4 = math.log10(y3), math.log10(y4)
    if x1 == x2 or y3 == y4:
        raise InputFileError(f"{where}: inconsistent calibration: the two X (or Y) points "
                             "have the same data value")
    P = np.array([[px[0] - px[1], px[2] - px[3]], [py[0] - py[1], py[2] - py[3]]])
    scale = max(1.0, float(np.abs(P).max()))
    if abs(np.linalg.det(P)) < 1e-9 * scale**2:
        raise InputFileError(f"{where}: calibration points are collinear (the X and Y axis "
                             "directions coincide)")
    A = np.diag([x1 - x2, y3 - y4]) @ np.linalg.inv(P)
    if axes.get("noRotation"):
        A = np.diag([(x2 - x1) / (px[1] - px[0]) if px[1] != px[0] else 0.0,
                     (y4 - y3) / (py[3] - py[2]) if py[3] != py[2] else 0.0])
    c = np.array([x1 - A[0, 0] * px[0] - A[0, 1] * py[0], y3 - A[1, 0] * px[2] - A[1, 1] * py[2]])
    return XYCalibration(A, c, log_x, log_y, (abs(x2 - x1), abs(y4 - y3)))


def read_wpd_json(path: str, mapping: dict[str, str], units: dict[str, str]) -> RawChannels:
    """A WebPlotDigitizer project: one channel per dataset, X = time."""
    text = read_text(path)
    try:
        project = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{path}, line {exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(project, dict) or "datasetColl" not in project or "axesColl" not in project:
        raise InputFileError(f"{path}: not a WebPlotDigitizer project (no axesColl/datasetColl)")
    calibrations = {a.get("name"): calibrate(a, f"{path}, axes {a.get('name')!r}")
                    for a in project["axesColl"]}
    out = RawChannels(path=path, reader="wpd-json", uniform=False)
    disagreements: list[dict[str, Any]] = []
    for k, dataset in enumerate(project["datasetColl"], 1):
        name_raw = str(dataset.get("name", f"dataset {k}"))
        where = f"{path}, dataset {name_raw!r}"
        cal = calibrations.get(dataset.get("axesName"))
        if cal is None:
            raise InputFileError(f"{where}: axes {dataset.get('axesName')!r} not in axesColl")
        data = dataset.get("data") or []
        if len(data) < 2:
            raise InputFileError(f"{where}: fewer than two digitized points")
        try:
            px = np.array([float(p["x"]) for p in data])
            py = np.array([float(p["y"]) for p in data])
        except (KeyError, TypeError, ValueError):
            raise InputFileError(f"{where}: every point needs numeric pixel x and y") from None
        t, x = cal.to_data(px, py)
        for i, p in enumerate(data):
            stored = p.get("value")
            if stored is None or len(stored) != 2:
                continue
            try:
                sx, sy = float(stored[0]), float(stored[1])
            except (TypeError, ValueError):
                continue
            err = max(abs(sx - t[i]) / cal.span[0], abs(sy - x[i]) / cal.span[1])
            if err > VALUE_TOLERANCE:
                disagreements.append({"dataset": name_raw, "point": i + 1,
                                      "stored": [sx, sy], "from_pixels": [t[i], x[i]]})
        _add_digitized(out, name_raw, t, x, mapping, units, where)
    out.notes["value_disagreements"] = disagreements
    return out


def _add_digitized(out: RawChannels, name_raw: str, t: np.ndarray, x: np.ndarray,
                   mapping: dict[str, str], units: dict[str, str], where: str) -> None:
    base, unit = split_header(name_raw)
    name, unit = resolve(base, unit, mapping, units, where)
    order = np.argsort(t, kind="stable")
    t, x = t[order], x[order]
    if np.any(np.diff(t) == 0):
        i = int(np.argmax(np.diff(t) == 0)) + 1
        raise InputFileError(f"{where}: two points at the same time t = {t[i]:g}")
    values, unit_si = to_si(x, unit, name, where)
    if name in out.channels:
        raise InputFileError(f"{where}: channel {name!r} appears twice")
    out.channels[name] = RawChannel(t, values, unit_si, name_raw)


def read_wpd_csv(path: str, mapping: dict[str, str], units: dict[str, str],
                 default_name: str | None = None) -> RawChannels:
    """A WebPlotDigitizer CSV export: "export all" (row 1 dataset names, row 2 X,Y, blank
    padding) or a single dataset (X,Y rows, named by --map or the file name)."""
    text = read_text(path)
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:  # e.g. a lone carriage return inside a cell
        raise InputFileError(f"{path}: not a readable CSV table ({exc})") from None
    out = RawChannels(path=path, reader="wpd-csv", uniform=False)
    if len(rows) >= 2 and rows[1] and all(c.strip().upper() in ("X", "Y", "") for c in rows[1]) \
            and any(c.strip() for c in rows[0]):
        names = rows[0]
        for j in range(0, len(names), 2):
            name_raw = names[j].strip()
            if not name_raw:
                continue
            pts = []
            for line_no, row in enumerate(rows[2:], 3):
                cells = [*row[j:j + 2], "", ""]
                if not cells[0].strip() and not cells[1].strip():
                    continue
                pts.append(_pair(cells[0], cells[1], path, line_no, j + 1))
            if len(pts) < 2:
                raise InputFileError(f"{path}, dataset {name_raw!r}: fewer than two points")
            arr = np.asarray(pts)
            _add_digitized(out, name_raw, arr[:, 0], arr[:, 1], mapping, units,
                           f"{path}, dataset {name_raw!r}")
        return out
    pts = []
    for line_no, row in enumerate(rows, 1):
        if not row or not any(c.strip() for c in row):
            continue
        if line_no == 1 and not is_number(row[0]):
            continue  # a header row such as "x,y"
        if len(row) < 2:
            raise InputFileError(f"{path}, line {line_no}: expected two numbers X,Y")
        pts.append(_pair(row[0], row[1], path, line_no, 1))
    if len(pts) < 2:
        raise InputFileError(f"{path}: fewer than two digitized points")
    # A single dataset is named by the file (``beta[deg].csv``) or by --map STEM=CHANNEL.
    name_raw = default_name or Path(path).stem
    arr = np.asarray(pts)
    _add_digitized(out, name_raw, arr[:, 0], arr[:, 1], mapping, units, path)
    return out


def _pair(a: str, b: str, path: str, line_no: int, col: int) -> tuple[float, float]:
    try:
        x, y = float(a), float(b)
    except ValueError:
        raise InputFileError(f"{path}, line {line_no}, column {col}: non-numeric X,Y pair "
                             f"{a!r},{b!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputFileError(f"{path}, line {line_no}, column {col}: NaN or infinite value")
    return x, y
