"""Reference route: descent along the gradient of the distance field.

Works in cell coordinates (u = column, v = row, cell centres at integers). The descent
follows the bilinearly interpolated gradient of the field in steps of a fraction of a cell;
whenever that stalls (or would enter an impassable cell) it finishes with steepest descent
on the target field over the 8-neighbourhood, which strictly decreases at every step and so
always reaches the goal seeds: the route ends at the goal or the caller gets an error.

The descent zig-zags across the field's valleys (a gradient step is a fraction of a cell
along a gradient interpolated between cells, and in narrow corridors it bounces between the
walls' slopes): on MovingAI maps its length was up to 8 % above the field's value at the
start (185 of 975 cases above 3 %). So the descended route is then pulled taut
(:func:`_shortcut`), from the start and then from the goal, twice: each anchor is joined to
the farthest point of the route in line of sight through passable cells, which by the
triangle inequality never lengthens it and keeps it in the same corridors, and the taut route
is resampled at the descent's step, so consumers keep a dense route.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_STALL_STEPS = 24  # continuous steps without reaching a new lowest target cell → fall back
_LOOK_PAST = 8.0  # cells of hidden route the taut pass looks past for a vertex in sight
_TAUT_PASSES = 2  # forward-and-back pulls of the route


@numba.njit(cache=True)
def _cell_gradient(field, r, c):
    """Central-difference gradient (per cell) of ``field`` at cell (r, c), one-sided where a
    neighbour is outside or not finite (impassable/unreached)."""
    h, w = field.shape
    f = field[r, c]
    g = np.zeros(2)
    for axis in range(2):
        lo_ok = False
        hi_ok = False
        lo = 0.0
        hi = 0.0
        if axis == 0:
            if c > 0 and math.isfinite(field[r, c - 1]):
                lo_ok = True
                lo = field[r, c - 1]
            if c < w - 1 and math.isfinite(field[r, c + 1]):
                hi_ok = True
                hi = field[r, c + 1]
        else:
            if r > 0 and math.isfinite(field[r - 1, c]):
                lo_ok = True
                lo = field[r - 1, c]
            if r < h - 1 and math.isfinite(field[r + 1, c]):
                hi_ok = True
                hi = field[r + 1, c]
        if lo_ok and hi_ok:
            g[axis] = 0.5 * (hi - lo)
        elif hi_ok:
            g[axis] = hi - f
        elif lo_ok:
            g[axis] = f - lo
    return g


@numba.njit(cache=True)
def _gradient_at(field, u, v):
    """Bilinear blend of the cell gradients of the (up to 4) finite cells around (u, v)."""
    h, w = field.shape
    c0 = int(math.floor(u))
    r0 = int(math.floor(v))
    fu = u - c0
    fv = v - r0
    g = np.zeros(2)
    total = 0.0
    for dr in range(2):
        for dc in range(2):
            r = r0 + dr
            c = c0 + dc
            if r < 0 or r >= h or c < 0 or c >= w or not math.isfinite(field[r, c]):
                continue
            weight = (fu if dc else 1.0 - fu) * (fv if dr else 1.0 - fv)
            if weight <= 0.0:
                continue
            g += weight * _cell_gradient(field, r, c)
            total += weight
    if total > 0.0:
        g /= total
    return g


@numba.njit(cache=True)
def _passable_at(passable, u, v):
    r = int(math.floor(v + 0.5))
    c = int(math.floor(u + 0.5))
    h, w = passable.shape
    return 0 <= r < h and 0 <= c < w and passable[r, c]


@numba.njit(cache=True)
def line_clear(passable, u0, v0, u1, v1):
    """True when the segment (u0, v0)–(u1, v1) (cell coordinates) crosses only passable
    cells: exact grid traversal (Amanatides–Woo). Through a cell corner it needs one of the
    two side cells passable, the wave's no-squeezing rule. Symmetric in its endpoints (an
    endpoint on a cell edge counts the cell above/right of it), so the seeds of the wave
    and the end of the route agree."""
    if (u1, v1) < (u0, v0):
        u0, v0, u1, v1 = u1, v1, u0, v0
    h, w = passable.shape
    x0 = u0 + 0.5
    y0 = v0 + 0.5
    x1 = u1 + 0.5
    y1 = v1 + 0.5
    cx = int(math.floor(x0))
    cy = int(math.floor(y0))
    dx = x1 - x0
    dy = y1 - y0
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    # parameter t ∈ [0, 1] along the segment at the next vertical / horizontal cell edge
    tdx = abs(1.0 / dx) if dx != 0 else math.inf
    tdy = abs(1.0 / dy) if dy != 0 else math.inf
    tx = ((cx + 1 - x0) if dx > 0 else (x0 - cx)) * tdx if dx != 0 else math.inf
    ty = ((cy + 1 - y0) if dy > 0 else (y0 - cy)) * tdy if dy != 0 else math.inf
    for _ in range(int(abs(dx)) + int(abs(dy)) + 4):
        if not (0 <= cy < h and 0 <= cx < w and passable[cy, cx]):
            return False
        if min(tx, ty) >= 1.0 - 1e-9:
            return True  # the segment ends in (or on the edge of) this cell
        if abs(tx - ty) < 1e-9:
            side_x = 0 <= cx + sx < w and passable[cy, cx + sx]
            side_y = 0 <= cy + sy < h and passable[cy + sy, cx]
            if not (side_x or side_y):
                return False
            cx += sx
            cy += sy
            tx += tdx
            ty += tdy
        elif tx < ty:
            cx += sx
            tx += tdx
        else:
            cy += sy
            ty += tdy
    return False


@numba.njit(cache=True)
def _descend(field, target, passable, start_u, start_v, goal_u, goal_v, seed_radius, step):
    h, w = field.shape
    capacity = 1024
    out = np.empty((capacity, 2))
    n = 0
    out[0, 0] = start_u
    out[0, 1] = start_v
    n = 1
    u = start_u
    v = start_v
    best_target = math.inf
    stall = 0
    max_steps = int(4.0 * (h + w) / step) + 1000
    continuous = True
    for _ in range(max_steps + h * w):
        r = int(math.floor(v + 0.5))
        c = int(math.floor(u + 0.5))
        if (math.hypot(goal_u - u, goal_v - v) <= seed_radius
                and line_clear(passable, u, v, goal_u, goal_v)):
            break
        if continuous:
            g = _gradient_at(field, u, v)
            norm = math.hypot(g[0], g[1])
            moved = False
            if norm > 1e-12:
                nu = u - step * g[0] / norm
                nv = v - step * g[1] / norm
                if (_passable_at(passable, nu, nv)
                        and _passable_at(passable, 0.5 * (u + nu), 0.5 * (v + nv))):
                    u = nu
                    v = nv
                    moved = True
            nr = int(math.floor(v + 0.5))
            nc = int(math.floor(u + 0.5))
            if moved and target[nr, nc] < best_target:
                best_target = target[nr, nc]
                stall = 0
            else:
                stall += 1
            if not moved or stall > _STALL_STEPS or _ >= max_steps:
                continuous = False
                continue
        else:
            # steepest descent of the target over the 8-neighbourhood (strictly decreasing)
            best = target[r, c]
            br = -1
            bc = -1
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr = r + dr
                    cc = c + dc
                    if (dr == 0 and dc == 0) or rr < 0 or rr >= h or cc < 0 or cc >= w:
                        continue
                    if not passable[rr, cc]:
                        continue
                    if dr != 0 and dc != 0 and not (passable[r, cc] or passable[rr, c]):
                        continue  # no squeezing between diagonal obstacle corners
                    if target[rr, cc] < best:
                        best = target[rr, cc]
                        br = rr
                        bc = cc
            if br < 0:
                return out[:0]  # local minimum of the target: cannot happen for a valid wave
            u = float(bc)
            v = float(br)
        if n == capacity:
            capacity *= 2
            grown = np.empty((capacity, 2))
            grown[:n] = out[:n]
            out = grown
        out[n, 0] = u
        out[n, 1] = v
        n += 1
    if n == capacity:
        grown = np.empty((capacity + 1, 2))
        grown[:n] = out[:n]
        out = grown
    out[n, 0] = goal_u
    out[n, 1] = goal_v
    return out[: n + 1]


@numba.njit(cache=True)
def _visible(passable, a, b):
    return line_clear(passable, a[0], a[1], b[0], b[1])


@numba.njit(cache=True)
def _shortcut(passable, route, step, look_past):
    """``route`` (N, 2, cells) pulled taut through ``passable`` and resampled every ``step``
    cells or closer. From each anchor (a point of the route), the next anchor is the farthest
    point of the route in line of sight: the last vertex seen before ``look_past`` hidden ones
    in a row, then the farthest point of the segment after it (bisection), so the route cuts
    the corners the descent went round. Each chord replaces a piece of the route between two
    of its points: the taut route is never longer."""
    n = route.shape[0]
    taut = np.empty((2 * n, 2))
    taut[0] = route[0]
    count = 1
    anchor = route[0].copy()
    i = 0  # the anchor lies on the segment route[i] → route[i + 1]
    while i < n - 1:
        nxt = -1
        hidden = 0
        j = i + 1
        while j < n and hidden <= look_past:
            if _visible(passable, anchor, route[j]):
                nxt = j
                hidden = 0
            else:
                hidden += 1
            j += 1
        if nxt < 0:  # not even the next vertex in sight (a corner the descent grazed)
            nxt = i + 1
            point = route[nxt].copy()
        else:
            point = route[nxt].copy()
            if nxt < n - 1:
                lo = 0.0
                hi = 1.0
                for _ in range(12):
                    mid = 0.5 * (lo + hi)
                    probe = route[nxt] + (route[nxt + 1] - route[nxt]) * mid
                    if _visible(passable, anchor, probe):
                        lo = mid
                    else:
                        hi = mid
                point = route[nxt] + (route[nxt + 1] - route[nxt]) * lo
        taut[count] = point
        count += 1
        anchor = point
        i = nxt
    if taut[count - 1, 0] != route[n - 1, 0] or taut[count - 1, 1] != route[n - 1, 1]:
        taut[count] = route[n - 1]
        count += 1
    total = 0
    for k in range(count - 1):
        total += max(1, int(math.ceil(math.hypot(taut[k + 1, 0] - taut[k, 0],
                                                 taut[k + 1, 1] - taut[k, 1]) / step)))
    out = np.empty((total + 1, 2))
    out[0] = taut[0]
    m = 1
    for k in range(count - 1):
        a = taut[k]
        b = taut[k + 1]
        pieces = max(1, int(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / step)))
        for q in range(1, pieces + 1):
            out[m] = a + (b - a) * (q / pieces)
            m += 1
    return out


def descend(field: np.ndarray, target: np.ndarray, passable: np.ndarray,
            start_uv: tuple[float, float], goal_uv: tuple[float, float],
            seed_radius: float, step: float) -> np.ndarray | None:
    """Route (N, 2) in cell coordinates from ``start_uv`` to ``goal_uv``, or None if the
    target field has no descent from the start (a broken field).

    ``field``: distance field (any units, inf impassable); ``target``: travelled distance in
    CELLS (inf unreached); the start cell must be passable with a finite target. The route
    ends with a straight segment once the goal is within ``seed_radius`` cells and in line of
    sight (:func:`line_clear`, the test that chose the wave's seeds), and is then pulled taut
    through the passable cells (never longer than the descent) and resampled every ``step``
    cells. ``step``: cells per continuous step.
    """
    passable = np.ascontiguousarray(passable, np.bool_)
    route = _descend(np.ascontiguousarray(field, np.float64),
                     np.ascontiguousarray(target, np.float64), passable,
                     float(start_uv[0]), float(start_uv[1]), float(goal_uv[0]),
                     float(goal_uv[1]), float(seed_radius), float(step))
    if not len(route):
        return None
    look_past = int(math.ceil(_LOOK_PAST / step))
    for _ in range(_TAUT_PASSES):  # greedy from one end overshoots a corner; from the other
        route = _shortcut(passable, route, float(step), look_past)[::-1]  # end it finds it
        route = np.ascontiguousarray(_shortcut(passable, route, float(step), look_past)[::-1])
    return route
