r"""Expert demonstrations: the file format, a validating loader and a writer.

A demonstration is one pose an expert sonographer chose as normal to the skin, in the same
nominal frame as the search (DESIGN.md section 2): the in-plane and out-plane angles in degrees,
where it was taken (the scene or body, and the region on it), and optionally the axial force the
expert pressed with and a quality score. :mod:`rusopt_mobo.priors` fits a prior density over the
search space from a set of them.

File format (CSV with a header, or JSON)
----------------------------------------

=================  ========  =================================================================
column             required  meaning
=================  ========  =================================================================
``scene``          yes       the body or phantom the pose was taken on (free text, non-empty)
``region``         yes       where on it (free text, non-empty; e.g. ``abdomen_left``)
``in_plane_deg``   yes       in-plane angle (about probe y), degrees, finite, within the limits
``out_plane_deg``  yes       out-plane angle (about probe x), degrees, finite, within the limits
``force_n``        no        axial force the expert pressed with, newtons, finite, > 0
``quality``        no        the expert's (or an image score's) rating in [0, 1]; the fitted
                             priors weight each demonstration by it (missing: weight 1)
=================  ========  =================================================================

CSV::

    scene,region,in_plane_deg,out_plane_deg,force_n,quality
    tilted,centre,5.8,-7.1,5.2,0.9
    tilted,centre,6.4,-8.3,,

An empty cell of an optional column means "not given". JSON is a list of objects with the same
keys, or an object ``{"demonstrations": [...]}``; ``null`` means "not given". Unknown columns are
refused (a misspelt ``qualty`` would otherwise be silently ignored).

Validation: every error is a :class:`~rusopt_mobo.errors.DemonstrationError` with a one-line
message naming the file and the row (``row 3 (line 4)`` in a CSV, ``record 3`` in JSON, both
counted from 1 over the data) or the header: a missing column, a value that is not a number, NaN
or infinity, an angle outside the search limits (or outside +/- ``MAX_LIMIT_DEG`` when no space
is given), a force <= 0, a quality outside [0, 1], an empty file.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Mapping, Sequence

import torch
from torch import Tensor

from rusopt_mobo.checks import as_real
from rusopt_mobo.errors import DemonstrationError
from rusopt_mobo.search_space import MAX_LIMIT_DEG, SearchSpace

REQUIRED_COLUMNS: tuple[str, ...] = ("scene", "region", "in_plane_deg", "out_plane_deg")
r"""Columns every demonstrations file must have."""

OPTIONAL_COLUMNS: tuple[str, ...] = ("force_n", "quality")
r"""Columns a demonstrations file may have; an empty cell (CSV) or ``null`` (JSON) is "not given"."""

COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + OPTIONAL_COLUMNS

_ANGLE_AXES: dict[str, str] = {"in_plane_deg": "in_plane", "out_plane_deg": "out_plane"}


@dataclass(frozen=True)
class Demonstration:
    r"""One expert-chosen probe pose.

    Attributes:
        scene: the body or phantom it was taken on.
        region: where on it.
        in_plane_deg: in-plane angle (about probe y), degrees, nominal frame.
        out_plane_deg: out-plane angle (about probe x), degrees, nominal frame.
        force_n: the axial force the expert pressed with, newtons, or ``None``.
        quality: a rating in [0, 1] (weights the demonstration in a fitted prior), or ``None``.
    """

    scene: str
    region: str
    in_plane_deg: float
    out_plane_deg: float
    force_n: float | None = None
    quality: float | None = None

    def __post_init__(self) -> None:
        # The file loaders' rules for one record, for records built in Python too: a string
        # angle was a bare ValueError, and quality 5 weighed a demonstration five times.
        for key in ("scene", "region"):
            text = getattr(self, key)
            if not isinstance(text, str) or not text.strip():
                # A blank one would be written by save_demonstrations and refused by the loaders.
                raise DemonstrationError(f"demonstration {key} must be non-blank text; got {text!r}")
        where = f"demonstration {self.scene}/{self.region}"
        for key in ("in_plane_deg", "out_plane_deg"):
            object.__setattr__(self, key, _real(where, key, getattr(self, key)))
        if self.force_n is not None:
            force = _real(where, "force_n", self.force_n)
            if force <= 0:
                raise DemonstrationError(f"{where}: force_n {force:g} must be > 0 N")
            object.__setattr__(self, "force_n", force)
        if self.quality is not None:
            quality = _real(where, "quality", self.quality)
            if not 0.0 <= quality <= 1.0:
                raise DemonstrationError(f"{where}: quality {quality:g} outside [0, 1]")
            object.__setattr__(self, "quality", quality)

    def angles_deg(self, space: SearchSpace) -> Tensor:
        r"""The searched angles of this pose, a ``d`` double tensor in ``space.names`` order, deg."""
        angles = {"in_plane": self.in_plane_deg, "out_plane": self.out_plane_deg}
        return torch.tensor([angles[name] for name in space.names], dtype=torch.double)


def _real(where: str, key: str, value: Any) -> float:
    number = as_real(value)
    if number is None or not math.isfinite(number):
        raise DemonstrationError(f"{where}: {key} must be a finite number; got {value!r}")
    return number


def _where(path: str, row: int | None, line: int | None) -> str:
    if row is None:
        return f"{path} header (line 1)" if line == 1 else f"{path}"
    return f"{path} row {row} (line {line})" if line is not None else f"{path} record {row}"


def _number(where: str, key: str, raw: Any) -> float:
    if isinstance(raw, bool):
        raise DemonstrationError(f"{where}: {key} {raw!r} is not a number")
    if isinstance(raw, str) and "_" in raw:
        # Python's float() reads "1_0" as 10: no spreadsheet writes that, so it is a typo.
        raise DemonstrationError(f"{where}: {key} {raw!r} is not a number")
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise DemonstrationError(f"{where}: {key} {raw!r} is not a number") from None
    except OverflowError:  # a JSON integer of hundreds of digits
        value = math.inf if raw > 0 else -math.inf
    if not math.isfinite(value):
        raise DemonstrationError(f"{where}: {key} is {value}; a finite number is required")
    return value


def _given(raw: Any) -> bool:
    return raw is not None and not (isinstance(raw, str) and raw.strip() == "")


def _record(
    where: str, fields: Mapping[str, Any], limits: dict[str, tuple[float, float]]
) -> Demonstration:
    for key in REQUIRED_COLUMNS:
        if key not in fields or not _given(fields[key]):
            raise DemonstrationError(f"{where}: missing value for required column {key!r}")
    text = {}
    for key in ("scene", "region"):
        raw = fields[key]
        if not isinstance(raw, str):
            raise DemonstrationError(f"{where}: {key} must be text; got {raw!r}")
        text[key] = raw.strip()
    angles = {}
    for key, axis in _ANGLE_AXES.items():
        value = _number(where, key, fields[key])
        _check_in_limits(where, key, value, limits[axis])
        angles[key] = value
    force = fields.get("force_n")
    force_n = None
    if _given(force):
        force_n = _number(where, "force_n", force)
        if force_n <= 0:
            raise DemonstrationError(f"{where}: force_n {force_n:g} must be > 0 N")
    raw_quality = fields.get("quality")
    quality = None
    if _given(raw_quality):
        quality = _number(where, "quality", raw_quality)
        if not 0.0 <= quality <= 1.0:
            raise DemonstrationError(f"{where}: quality {quality:g} outside [0, 1]")
    return Demonstration(
        text["scene"], text["region"], angles["in_plane_deg"], angles["out_plane_deg"], force_n,
        quality,
    )


def _check_in_limits(where: str, key: str, value: float, limits: tuple[float, float]) -> None:
    lo, hi = limits
    if not lo <= value <= hi:
        raise DemonstrationError(f"{where}: {key} {value:g} outside the search limits [{lo:g}, {hi:g}] deg")


def _limits(space: SearchSpace | None) -> dict[str, tuple[float, float]]:
    # Searched axes are checked against the search limits; an axis the space does not search
    # (or every axis, without a space) against the widest limits any search may have.
    limits = {axis: (-MAX_LIMIT_DEG, MAX_LIMIT_DEG) for axis in _ANGLE_AXES.values()}
    if space is not None:
        for axis in space.names:
            limits[axis] = space.limits_deg
    return limits


def _check_columns(where: str, columns: Iterable[str]) -> None:
    columns = list(columns)
    repeated = sorted({c for c in columns if columns.count(c) > 1})
    if repeated:
        raise DemonstrationError(f"{where}: column {repeated[0]!r} appears more than once")
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
    if missing:
        raise DemonstrationError(
            f"{where}: missing column {missing[0]!r}; required: {', '.join(REQUIRED_COLUMNS)}"
        )
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise DemonstrationError(
            f"{where}: unknown column {unknown[0]!r}; allowed: {', '.join(COLUMNS)}"
        )


def _load_csv(path: str, limits: dict[str, tuple[float, float]]) -> list[Demonstration]:
    # utf-8-sig: Excel's "CSV UTF-8" export starts with a byte-order mark.
    with open(path, newline="", encoding="utf-8-sig") as stream:
        reader = csv.reader(stream)
        try:
            header = next(reader)
        except StopIteration:
            raise DemonstrationError(f"{path}: empty file; expected a header line") from None
        header = [h.strip() for h in header]
        _check_columns(_where(path, None, 1), header)
        demos = []
        for row, cells in enumerate(reader, start=1):
            line = reader.line_num
            if not any(c.strip() for c in cells):
                continue  # blank lines are not demonstrations
            where = _where(path, row, line)
            if len(cells) > len(header):
                raise DemonstrationError(
                    f"{where}: {len(cells)} cells for {len(header)} columns"
                )
            fields = dict(zip(header, cells))  # a short row leaves trailing columns missing
            demos.append(_record(where, fields, limits))
    return demos


def _load_json(path: str, limits: dict[str, tuple[float, float]]) -> list[Demonstration]:
    with open(path, encoding="utf-8-sig") as stream:
        try:
            data = json.load(stream)
        except json.JSONDecodeError as exc:
            raise DemonstrationError(
                f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})"
            ) from None
    if isinstance(data, Mapping):
        if "demonstrations" not in data:
            raise DemonstrationError(f"{path}: a JSON object needs a 'demonstrations' list")
        data = data["demonstrations"]
    if not isinstance(data, list):
        raise DemonstrationError(
            f"{path}: expected a list of demonstration objects; got {type(data).__name__}"
        )
    demos = []
    for row, fields in enumerate(data, start=1):
        where = _where(path, row, None)
        if not isinstance(fields, Mapping):
            raise DemonstrationError(f"{where}: expected an object; got {type(fields).__name__}")
        _check_columns(where, fields.keys())
        demos.append(_record(where, fields, limits))
    return demos


def load_demonstrations(
    path: str | os.PathLike[str], space: SearchSpace | None = None
) -> list[Demonstration]:
    r"""Read and validate a demonstrations file (CSV, or JSON if it ends in ``.json``).

    Args:
        path: the file; the format is described in this module's docstring.
        space: if given, the searched angles must lie within its limits (the prior lives on
            them); angles not searched, or all of them without a space, within
            ``+/- MAX_LIMIT_DEG``.

    Returns:
        The demonstrations in file order (at least one).

    Raises:
        DemonstrationError: one line naming the file and the row or header: the file cannot
            be read, a column is missing or unknown, a value is not a finite number, an angle is
            outside the limits, a force is <= 0, a quality is outside [0, 1], or there are no
            demonstrations.
    """
    path = os.fspath(path)
    limits = _limits(space)
    try:
        if path.lower().endswith(".json"):
            demos = _load_json(path, limits)
        else:
            demos = _load_csv(path, limits)
    except OSError as exc:
        raise DemonstrationError(
            f"cannot read demonstrations file {path!r}: {exc.strerror or exc}"
        ) from None
    except UnicodeDecodeError:
        raise DemonstrationError(f"{path}: not a UTF-8 text file") from None
    except csv.Error as exc:
        raise DemonstrationError(f"{path}: malformed CSV ({exc})") from None
    if not demos:
        what = "an empty list" if path.lower().endswith(".json") else "only a header"
        raise DemonstrationError(f"{path}: no demonstrations ({what})")
    return demos


def save_demonstrations(
    demonstrations: Sequence[Demonstration], path: str | os.PathLike[str]
) -> None:
    r"""Write demonstrations in the documented format (JSON if ``path`` ends in ``.json``).

    Args:
        demonstrations: the records to write.
        path: the file; CSV unless the name ends in ``.json``.
    """
    path = os.fspath(path)
    rows = [asdict(d) for d in demonstrations]
    if path.lower().endswith(".json"):
        with open(path, "w", encoding="utf-8") as stream:
            json.dump({"demonstrations": rows}, stream, indent=1)
        return
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(COLUMNS))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})


def select_demonstrations(
    demonstrations: Sequence[Demonstration],
    *,
    scene: str | None = None,
    region: str | None = None,
) -> list[Demonstration]:
    r"""The demonstrations taken on ``scene`` and ``region`` (``None`` matches any).

    Raises:
        DemonstrationError: if none match (the message lists what there is).
    """
    chosen = [
        d
        for d in demonstrations
        if (scene is None or d.scene == scene) and (region is None or d.region == region)
    ]
    if not chosen:
        have = sorted({f"{d.scene}/{d.region}" for d in demonstrations})
        wanted = ", ".join(f"{what} {value!r}" for what, value in (("scene", scene), ("region", region)) if value is not None)
        raise DemonstrationError(f"no demonstrations for {wanted or 'any scene'}; the file has: {', '.join(have)}")
    return chosen


def demonstration_angles(
    demonstrations: Sequence[Demonstration], space: SearchSpace
) -> tuple[Tensor, Tensor]:
    r"""The searched angles and weights of demonstrations, as tensors for fitting a prior.

    Args:
        demonstrations: at least one demonstration.
        space: which angles are searched.

    Returns:
        ``(x_deg, weights)``: an ``n x d`` double tensor of angles in ``space.names`` order,
        degrees, and an ``n`` tensor of weights (the quality, 1 where it is not given).

    Raises:
        DemonstrationError: if there are no demonstrations or every weight is zero.
    """
    if not demonstrations:
        raise DemonstrationError("no demonstrations to fit a prior on")
    wrong = [d for d in demonstrations if not isinstance(d, Demonstration)]
    if wrong:
        raise DemonstrationError(
            f"demonstrations must be Demonstration records (load_demonstrations reads a file); "
            f"got {type(wrong[0]).__name__}"
        )
    for d in demonstrations:
        # A file's searched angles are checked against the limits as it is read; these may
        # have been built in Python (40 deg in a [-15, 15] space had fitted a prior silently).
        for name in space.names:
            _check_in_limits(f"demonstration {d.scene}/{d.region}", f"{name}_deg", getattr(d, f"{name}_deg"), space.limits_deg)
    x_deg = torch.stack([d.angles_deg(space) for d in demonstrations])
    weights = torch.tensor(
        [1.0 if d.quality is None else d.quality for d in demonstrations], dtype=torch.double
    )
    if float(weights.sum()) <= 0.0:
        where = ", ".join(sorted({f"{d.scene}/{d.region}" for d in demonstrations}))
        raise DemonstrationError(
            f"every demonstration ({len(demonstrations)}, of {where}) has quality 0: nothing to "
            "fit a prior on"
        )
    return x_deg, weights
