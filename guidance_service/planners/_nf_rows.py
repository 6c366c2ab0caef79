"""Candidate tables of the navigation-function step (5.6): the offsets of the ring of Chebyshev
radius ``1..n_r`` about the current node in row-major order (and the node itself, last), their
features ``[dn, de, 1, l^2, l dn, l de, l]`` (``l = |(dn, de)|``: squared distances to points
become matrix products ``|o|^2 - 2 o.q + |q|^2``) and the rows a step can choose (Chebyshev
distance ``>= min_step_cells``). Shared by the planner and its kernels; memoised, read-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


def features(dn: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Per-offset features ``[dn, de, 1, l^2, l dn, l de, l]`` (``l = |(dn, de)|``), so that the
    squared distances of the step are matrix products (see :func:`_step`)."""
    length = np.hypot(dn, de)
    return np.stack((dn, de, np.ones_like(dn), length * length, length * dn, length * de, length), axis=1)


@dataclass(frozen=True, slots=True)
class Ring:
    """Candidate offsets of (5.6) in row-major order, plus ``(0, 0)`` (the current node) last."""

    di: np.ndarray
    dj: np.ndarray
    dn: np.ndarray  # metres north
    de: np.ndarray  # metres east
    feat: np.ndarray  # (M + 1, 7) features
    feat4: np.ndarray  # its first four columns (squared distances to points)
    reach_m: float  # largest offset
    reach_sq_m: float  # the same as sqrt(max(dn^2 + de^2)) (colregs_filter's expression)
    cheb: np.ndarray  # Chebyshev grid distance from the current node (0 for the node itself)
    safe_len: np.ndarray  # |offset|, 1 where it is 0 (the divisor of the turn angle)
    origin: np.ndarray  # |offset| == 0 (the current node)


@lru_cache(maxsize=32)
def ring_table(n_r: int, d_x: float, d_y: float) -> Ring:
    """Offsets with Chebyshev norm 1..n_r and the current node (memoised, read-only arrays)."""
    r = np.arange(-n_r, n_r + 1)
    di, dj = np.meshgrid(r, r, indexing="ij")
    keep = (di != 0) | (dj != 0)
    di = np.append(di[keep], 0)
    dj = np.append(dj[keep], 0)
    dn = di * d_x
    de = dj * d_y
    feat = features(dn, de)
    ring = Ring(
        di,
        dj,
        dn,
        de,
        feat,
        feat[:, :4].copy(),
        float(feat[:, 6].max()),
        float(np.sqrt(np.max(dn * dn + de * de))),
        *ring_tables(di, dj, feat),
    )
    for a in (di, dj, dn, de, feat, ring.feat4, ring.cheb, ring.safe_len, ring.origin):
        a.flags.writeable = False
    return ring


def ring_tables(
    di: np.ndarray, dj: np.ndarray, feat: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cheb``, ``safe_len`` and ``origin`` of :class:`Ring`."""
    length = feat[:, 6]
    return np.maximum(np.abs(di), np.abs(dj)), np.where(length > 0.0, length, 1.0), length == 0.0


def single_ring(dn: float, de: float) -> Ring:
    """A one-row "ring": the offset ``(dn, de)`` (the target) for :func:`_clearance`."""
    a = np.array([dn])
    b = np.array([de])
    feat = features(a, b)
    z = np.zeros(1, dtype=int)
    return Ring(z, z, a, b, feat, feat[:, :4].copy(), 0.0, 0.0, *ring_tables(z, z, feat))


@dataclass(frozen=True, slots=True, eq=False)
class Rows:
    """The ring rows a step can choose, in row-major order (:func:`row_table`), then the current node
    (the last row); with ``dn``, ``de``, ``safe_len`` and ``origin`` as in :class:`Ring`."""

    ring: Ring
    index: np.ndarray  # the rows' positions in ``ring`` (the current node last)
    di: np.ndarray
    dj: np.ndarray
    dn: np.ndarray
    de: np.ndarray
    length: np.ndarray  # |offset| (ring.feat[:, 6])
    safe_len: np.ndarray
    origin: np.ndarray  # only the last row
    runs: tuple[tuple[int, int], ...]  # ``index`` as runs of consecutive ring rows [a, b)
    dn_list: tuple[float, ...]  # ``dn`` and ``de`` as Python floats
    de_list: tuple[float, ...]


@lru_cache(maxsize=32)
def row_table(n_r: int, d_x: float, d_y: float, min_step_cells: int) -> Rows:
    """The rows of :func:`ring_table` with Chebyshev distance ``>= max(min_step_cells, 1)`` (the only
    ones a step can choose) and the current node (memoised, read-only arrays)."""
    ring = ring_table(n_r, d_x, d_y)
    index = np.append(np.flatnonzero(ring.cheb >= max(min_step_cells, 1)), ring.dn.shape[0] - 1)
    starts = [0, *np.flatnonzero(np.diff(index) != 1) + 1]
    ends = [*starts[1:], index.shape[0]]
    rows = Rows(
        ring,
        index,
        *(
            a[index]
            for a in (ring.di, ring.dj, ring.dn, ring.de, ring.feat[:, 6], ring.safe_len, ring.origin)
        ),
        tuple((int(index[a]), int(index[b - 1]) + 1) for a, b in zip(starts, ends, strict=True)),
        tuple(ring.dn[index].tolist()),
        tuple(ring.de[index].tolist()),
    )
    for a in (index, rows.di, rows.dj, rows.dn, rows.de, rows.length, rows.safe_len, rows.origin):
        a.flags.writeable = False
    return rows
