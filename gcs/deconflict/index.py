"""Pruning index of the fixed (already planned) trajectories: which pieces can come near a query.

The prioritised planner checks each vehicle against every vehicle planned before it. Most of
those never come near: this index keeps the pieces (:mod:`gcs.deconflict.shift`) of all fixed
trajectories in a uniform grid of horizontal cells and time buckets, so a query only looks at
pieces that share a cell (and, for short shift ranges, a time bucket) with one of its own.

Registration is conservative: a fixed piece goes into every cell its box, grown by the
cylinder's radius, touches, and into every time bucket its time span touches; pieces longer than
:data:`LONG_S` (the end holds, long hovers) go into a cell-only table. A query piece looks up the
cells its own box touches, and the buckets its span shifted by ``[d_lo, d_hi]`` touches (or every
bucket, through the cell-only table, when that range is wide). Two pieces whose grown boxes
overlap share a cell; two pieces whose time spans can overlap under some shift of the range share
a bucket. So what the index leaves out provably cannot conflict: it prunes, never decides. The
returned pairs are then cut by exact box and time-window tests.
"""

from __future__ import annotations

import numpy as np

from gcs.core.arrays import ranks
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.deconflict.shift import PIECE_FIELDS, Pieces, pieces_of

#: Horizontal cell size (m) and time bucket length (s) of the grid.
CELL_M = 24.0
BUCKET_S = 8.0
#: Pieces longer than this (s) are indexed by cell only.
LONG_S = 4 * BUCKET_S
#: A query whose shifted span covers more buckets than this uses the cell-only tables.
MAX_BUCKETS = 12


def _cells(lo: np.ndarray, hi: np.ndarray, grow_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per box, the (row-major) cell keys it touches grown by ``grow_m``: (owner, key)."""
    x0 = np.floor((lo[:, 0] - grow_m) / CELL_M).astype(np.int64)
    x1 = np.floor((hi[:, 0] + grow_m) / CELL_M).astype(np.int64)
    y0 = np.floor((lo[:, 1] - grow_m) / CELL_M).astype(np.int64)
    y1 = np.floor((hi[:, 1] + grow_m) / CELL_M).astype(np.int64)
    nx, ny = x1 - x0 + 1, y1 - y0 + 1
    cnt = nx * ny
    owner = np.repeat(np.arange(lo.shape[0]), cnt)
    local = ranks(cnt)
    cx = x0[owner] + local // ny[owner]
    cy = y0[owner] + local % ny[owner]
    return owner, (cx << 24) + cy


def _buckets(t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per span, the time buckets it touches: (owner, bucket)."""
    b0 = np.floor(t0 / BUCKET_S).astype(np.int64)
    b1 = np.floor(t1 / BUCKET_S).astype(np.int64)
    cnt = b1 - b0 + 1
    owner = np.repeat(np.arange(t0.size), cnt)
    local = ranks(cnt)
    return owner, b0[owner] + local


def _cell_time_keys(cells, t0, t1):
    """(owner, key) over cells x buckets of every box and span; ``cells``: the boxes'
    :func:`_cells`, owners indexing ``t0`` / ``t1``."""
    co, ck = cells
    bo, bk = _buckets(t0, t1)
    nb = np.bincount(bo, minlength=t0.size)
    start = np.concatenate([[0], np.cumsum(nb)[:-1]])
    rep = nb[co]
    owner = np.repeat(co, rep)
    local = ranks(rep)
    bucket = bk[start[owner] + local]
    return owner, np.repeat(ck, rep) * 1_000_003 + bucket


class FixedIndex:
    """The pieces of every fixed trajectory, indexed by cell and time bucket.

    ``grow_m`` is the largest cylinder radius it will be queried with.
    """

    def __init__(self, grow_m: float):
        self.grow_m = float(grow_m)
        self._size = 0
        self._timed: dict[int, list[np.ndarray]] = {}
        self._by_cell: dict[int, list[np.ndarray]] = {}
        self._long: dict[int, list[np.ndarray]] = {}
        # every registered piece's fields in arrays grown by doubling (re-joining all parts
        # after each vehicle cost time quadratic in the fleet), and the box corners by axis
        self._buf: dict[str, np.ndarray] = {}
        self._owner = np.zeros(0, dtype=np.int64)
        self._lo_t = np.zeros((3, 0))
        self._hi_t = np.zeros((3, 0))

    def __len__(self) -> int:
        return self._size

    def add(self, owner: int, pieces: Pieces) -> None:
        """Register the pieces of vehicle ``owner``."""
        first = self._size
        ids = first + np.arange(len(pieces))
        long = (pieces.t1_s - pieces.t0_s) > LONG_S
        k = np.flatnonzero(long)
        if k.size:
            own, key = _cells(pieces.lo_m[k], pieces.hi_m[k], self.grow_m)
            _register(self._long, key, ids[k][own])
        k = np.flatnonzero(~long)
        if k.size:
            cells = _cells(pieces.lo_m[k], pieces.hi_m[k], self.grow_m)
            _register(self._by_cell, cells[1], ids[k][cells[0]])
            own, key = _cell_time_keys(cells, pieces.t0_s[k], pieces.t1_s[k])
            _register(self._timed, key, ids[k][own])
        end = first + len(pieces)
        if end > self._owner.size:
            cap = max(2 * self._owner.size, end, 1024)
            self._buf = {f: _grown(self._buf.get(f), getattr(pieces, f), first, cap)
                         for f in PIECE_FIELDS}
            self._owner = _grown(self._owner, self._owner, first, cap)
            self._lo_t = _grown(self._lo_t.T, pieces.lo_m, first, cap).T.copy()
            self._hi_t = _grown(self._hi_t.T, pieces.hi_m, first, cap).T.copy()
        for f in PIECE_FIELDS:
            self._buf[f][first:end] = getattr(pieces, f)
        self._owner[first:end] = owner
        self._lo_t[:, first:end] = pieces.lo_m.T
        self._hi_t[:, first:end] = pieces.hi_m.T
        self._size = end

    def _columns(self) -> tuple[np.ndarray, np.ndarray]:
        """The fixed pieces' box corners as (3, N) rows (gathers per axis are contiguous)."""
        return self._lo_t[:, :self._size], self._hi_t[:, :self._size]

    def pieces(self) -> tuple[Pieces, np.ndarray]:
        """All fixed pieces as one :class:`Pieces` (views), and the owner of each."""
        n = self._size
        if not self._buf:
            # what the pieces of no track look like (their shapes and types)
            none = pieces_of(Trajectory(np.zeros(1), np.zeros((1, 3)), GeodeticOrigin(0, 0, 0)))
            return Pieces(**{f: getattr(none, f)[:0] for f in PIECE_FIELDS}), self._owner[:0]
        return Pieces(**{f: self._buf[f][:n] for f in PIECE_FIELDS}), self._owner[:n]

    def pairs(self, q: Pieces, d_lo_s: float, d_hi_s: float, h_m: float, v_m: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """Pairs (query piece, fixed piece) whose grown boxes overlap and whose time spans
        overlap for some shift in ``[d_lo_s, d_hi_s]`` (``h_m <= grow_m``)."""
        if self._size == 0 or len(q) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if h_m > self.grow_m + 1e-9:
            raise ValueError(f"index grown by {self.grow_m} m, queried with {h_m} m")
        qa, qb = [], []
        span = q.t1_s - q.t0_s + (d_hi_s - d_lo_s)
        narrow = (span <= MAX_BUCKETS * BUCKET_S) & ~q.hold
        # every piece's cells once: the long pieces are looked up from all of them, the
        # others by cell and time bucket (narrow) or by cell alone (wide)
        own, key = _cells(q.lo_m, q.hi_m, 0.0)
        on_narrow = narrow[own]
        sel = np.flatnonzero(narrow)
        if sel.size:
            pos = np.cumsum(narrow) - 1  # a narrow piece's place among them
            o2, k2 = _cell_time_keys((pos[own[on_narrow]], key[on_narrow]),
                                     q.t0_s[sel] + d_lo_s, q.t1_s[sel] + d_hi_s)
            a, b = _lookup(self._timed, k2, sel[o2])
            qa.append(a)
            qb.append(b)
        if not narrow.all():
            a, b = _lookup(self._by_cell, key[~on_narrow], own[~on_narrow])
            qa.append(a)
            qb.append(b)
        a, b = _lookup(self._long, key, own)
        qa.append(a)
        qb.append(b)
        ia, ib = np.concatenate(qa), np.concatenate(qb)
        if ia.size == 0:
            return ia, ib
        fp, _ = self.pieces()
        # shifted by d the query piece spans [t0 + d, t1 + d]: it must meet the fixed one
        ok = (fp.t0_s[ib] - q.t1_s[ia] <= d_hi_s) & (fp.t1_s[ib] - q.t0_s[ia] >= d_lo_s)
        ia, ib = ia[ok], ib[ok]
        lo_t, hi_t = self._columns()
        for axis, g in ((0, h_m), (1, h_m), (2, v_m)):
            ok = (q.lo_m[ia, axis] <= hi_t[axis][ib] + g) & (lo_t[axis][ib] <= q.hi_m[ia, axis] + g)
            ia, ib = ia[ok], ib[ok]
        # a pair sharing several cells or buckets was found several times
        code = np.unique(ia * self._size + ib)
        return code // self._size, code % self._size


def _grown(old: np.ndarray | None, like: np.ndarray, keep: int, cap: int) -> np.ndarray:
    """An array of ``cap`` rows shaped and typed like ``like``'s, the first ``keep`` of
    ``old`` copied in."""
    out = np.zeros((cap, *like.shape[1:]), dtype=like.dtype)
    if old is not None and keep:
        out[:keep] = old[:keep]
    return out


def _register(table: dict[int, list[np.ndarray]], key: np.ndarray, ids: np.ndarray) -> None:
    order = np.argsort(key, kind="stable")
    key, ids = key[order], ids[order]
    starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    for k, chunk in zip(key[starts].tolist(), np.split(ids, starts[1:]), strict=True):
        table.setdefault(k, []).append(chunk)


def _lookup(table: dict[int, list[np.ndarray]], key: np.ndarray, owner: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """All (owner, id) with id registered under the owner's key."""
    none = np.zeros(0, dtype=np.int64)
    if key.size == 0:
        return none, none
    uk, inv = np.unique(key, return_inverse=True)
    chunks = []
    for k in uk.tolist():
        ch = table.get(k)
        if ch is None:
            chunks.append(none)
            continue
        if len(ch) > 1:  # one array per key from now on (each add appends one per key)
            ch[:] = [np.concatenate(ch)]
        chunks.append(ch[0])
    cnt = np.array([c.size for c in chunks], dtype=np.int64)
    if cnt.sum() == 0:
        return none, none
    flat = np.concatenate(chunks)
    start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    rep = cnt[inv]
    a = np.repeat(owner, rep)
    local = ranks(rep)
    b = flat[np.repeat(start[inv], rep) + local]
    return a, b

