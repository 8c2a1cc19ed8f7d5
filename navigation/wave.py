"""Interpolated wavefront (fast marching, 8-neighbour simplex update) on a grid.

The value of a cell is the travelled distance, in cells, to the seeds through passable
cells. Each cell is updated from the triangles (orthogonal neighbour, diagonal neighbour)
of its 8-neighbourhood as in Konolige's LPN / Tsitsiklis' method, so distances are
any-angle (Euclidean-like), not 4/8-neighbour staircases. The wave never crosses an
impassable cell and never squeezes between two diagonally touching impassable cells.
"""

from __future__ import annotations

import math

import numba
import numpy as np

SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, inline="always")
def _triangle(ta, tb):
    """Arrival value from the orthogonal vertex (value ta, 1 cell away) and the diagonal
    vertex (tb), linearly interpolated along the segment between them (unit cells)."""
    u = ta - tb
    if u <= 0.0:
        return ta + 1.0
    if u >= 0.7071067811865476:
        return tb + SQRT2
    return ta + math.sqrt(1.0 - u * u)


BUCKET = 0.7
"""Bucket width (cells) of the queue. Every update exceeds the value it comes from by at
least 1/√2 > BUCKET, so cells of one bucket never update each other and processing the
buckets in order (any order inside one) gives exactly the fast-marching result in O(N)."""
N_BUCKETS = 64
"""Circular bucket ring; a pending value is at most √2 + BUCKET ahead of the current bucket
(3 buckets), the rest of the ring holds the spread of the seed values."""


@numba.njit(cache=True, inline="always")
def _link(head, nxt, prv, where, b, i):
    nxt[i] = head[b]
    prv[i] = -1
    if head[b] >= 0:
        prv[head[b]] = i
    head[b] = i
    where[i] = b


@numba.njit(cache=True, inline="always")
def _unlink(head, nxt, prv, where, i):
    b = where[i]
    if prv[i] >= 0:
        nxt[prv[i]] = nxt[i]
    else:
        head[b] = nxt[i]
    if nxt[i] >= 0:
        prv[nxt[i]] = prv[i]
    where[i] = -1


@numba.njit(cache=True)
def _march(passable, seeds, seed_values, stop_cell, stop_margin):
    """Fast marching on ``passable`` (H+2, W+2) padded with an impassable border.

    ``seeds`` are flat indices with their exact values (cells). With ``stop_cell`` >= 0 the
    march ends once the current bucket is past that cell's value + ``stop_margin``; cells
    not accepted by then stay inf. The queue is a ring of doubly linked bucket lists.
    """
    h, w = passable.shape
    n = h * w
    flat = passable.ravel()
    t = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    nxt = np.empty(n, np.int32)
    prv = np.empty(n, np.int32)
    where = np.full(n, -1, np.int8)
    head = np.full(N_BUCKETS, -1, np.int32)
    pending = 0
    first = np.inf
    for k in range(seeds.shape[0]):
        s = seeds[k]
        if seed_values[k] < t[s]:
            if where[s] >= 0:
                _unlink(head, nxt, prv, where, s)
                pending -= 1
            t[s] = seed_values[k]
            _link(head, nxt, prv, where, int(t[s] / BUCKET) % N_BUCKETS, s)
            pending += 1
            first = min(first, t[s])
    # 8 neighbour offsets, counter-clockwise from east: even = orthogonal, odd = diagonal.
    off = np.array([1, w + 1, w, w - 1, -1, -w - 1, -w, -w + 1], np.int64)
    limit = np.inf
    bucket = int(first / BUCKET) if pending > 0 else 0
    while pending > 0 and bucket * BUCKET <= limit:
        b = bucket % N_BUCKETS
        while head[b] >= 0:
            p = head[b]
            _unlink(head, nxt, prv, where, p)
            pending -= 1
            done[p] = True
            tp = t[p]
            if p == stop_cell:
                limit = tp + stop_margin
            for d in range(8):
                nb = p - off[d]  # p lies in direction d as seen from nb
                if not flat[nb] or done[nb]:
                    continue
                best = t[nb]
                if d % 2 == 0:
                    cand = tp + 1.0
                    if cand < best:
                        best = cand
                    # triangles with p as the orthogonal vertex: diagonals on both sides
                    q = nb + off[(d + 1) % 8]
                    if done[q]:
                        cand = _triangle(tp, t[q])
                        if cand < best:
                            best = cand
                    q = nb + off[(d + 7) % 8]
                    if done[q]:
                        cand = _triangle(tp, t[q])
                        if cand < best:
                            best = cand
                else:
                    oa = nb + off[(d + 7) % 8]
                    ob = nb + off[(d + 1) % 8]
                    # a diagonal step needs one free orthogonal: no squeezing between corners
                    if flat[oa] or flat[ob]:
                        cand = tp + SQRT2
                        if cand < best:
                            best = cand
                    if done[oa]:
                        cand = _triangle(t[oa], tp)
                        if cand < best:
                            best = cand
                    if done[ob]:
                        cand = _triangle(t[ob], tp)
                        if cand < best:
                            best = cand
                if best < t[nb]:
                    nb_bucket = int(best / BUCKET) % N_BUCKETS
                    if where[nb] != nb_bucket:
                        if where[nb] >= 0:
                            _unlink(head, nxt, prv, where, nb)
                        else:
                            pending += 1
                        _link(head, nxt, prv, where, nb_bucket, nb)
                    t[nb] = best
        bucket += 1
    for i in range(n):
        if not done[i]:
            t[i] = np.inf
    return t.reshape(h, w)


def march(passable: np.ndarray, seeds_rc: np.ndarray, seed_values: np.ndarray,
          stop_rc: tuple[int, int] | None = None, stop_margin: float = 0.0) -> np.ndarray:
    """Travelled distance (cells, float64, inf where not reached) from the seed cells.

    ``passable``: bool (H, W). ``seeds_rc``: int (K, 2) rows/cols of passable cells with
    their exact values ``seed_values`` (cells). ``stop_rc``: stop once the wave has passed
    that cell by ``stop_margin`` cells (None: fill everything reachable).
    """
    seed_values = np.asarray(seed_values, np.float64)
    if seed_values.size and np.ptp(seed_values) >= (N_BUCKETS - 4) * BUCKET:
        raise ValueError("seed values spread over more than the bucket ring holds")
    h, w = passable.shape
    padded = np.zeros((h + 2, w + 2), np.bool_)
    padded[1:-1, 1:-1] = passable
    seeds = ((np.asarray(seeds_rc, np.int64)[:, 0] + 1) * (w + 2)
             + np.asarray(seeds_rc, np.int64)[:, 1] + 1)
    stop = -1 if stop_rc is None else (stop_rc[0] + 1) * (w + 2) + stop_rc[1] + 1
    t = _march(padded, seeds, seed_values, stop, float(stop_margin))
    return t[1:-1, 1:-1]
