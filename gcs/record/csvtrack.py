"""Reader of the track CSV ``t_s,lat_deg,lon_deg,alt_m`` (altitude AMSL), with line numbers.

Columns may come in any order; extra columns are ignored; blank lines and lines starting with
``#`` are skipped. Times are taken as written (seconds since departure). The writer is
:mod:`gcs.core.trackcsv`.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gcs.core.trackcsv import HEADER
from gcs.errors import InputError
from gcs.record.files import Samples, where_from


def read(path: Path, *, system_id: int | None = None, strict: bool = False) -> Samples:
    """Samples of a track CSV; ``system_id`` is not used (a CSV holds one vehicle)."""
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte {e.start}): not a track CSV", path=path) from None
    rows = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    header_line = 0
    values: list[list[float]] = []
    labels: list[str] = []
    for row in _rows(rows, path):
        line = rows.line_num
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in row]
            header_line = line
            missing = [c for c in HEADER if c not in header]
            if missing:
                raise InputError(
                    f"missing column(s) {', '.join(missing)}; the header must name "
                    f"{','.join(HEADER)} (found {','.join(header)})",
                    path=path, where=f"line {line}",
                )
            cols = [header.index(c) for c in HEADER]
            continue
        if len(row) < len(header):
            raise InputError(
                f"{len(row)} fields where the header has {len(header)} (truncated line?)",
                path=path, where=f"line {line}",
            )
        parsed = []
        for name, c in zip(HEADER, cols, strict=True):
            cell = row[c].strip()
            try:
                parsed.append(float(cell))
            except ValueError:
                raise InputError(
                    f"{name}: {cell!r} is not a number", path=path, where=f"line {line}"
                ) from None
        values.append(parsed)
        labels.append(f"line {line}")
    if header is None:
        raise InputError(f"no header line ({','.join(HEADER)})", path=path)
    if not values:
        raise InputError("no data rows after the header", path=path, where=f"line {header_line}")
    table = np.asarray(values, dtype=float)
    return Samples(table[:, 0], table[:, 1], table[:, 2], table[:, 3], where_from(labels))


def _rows(rows: Any, path: Path) -> Iterator[list[str]]:
    try:
        yield from rows
    except csv.Error as e:
        raise InputError(f"not a CSV: {e}", path=path, where=f"line {rows.line_num}") from None
