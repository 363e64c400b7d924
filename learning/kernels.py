"""Compiled kernels (numba, nopython) for the hot parts of a GUARDIAN step, bit for bit.

A step at 64 BLUE vs 64 RED was some 150 small numpy calls, whose fixed costs, not their
arithmetic, were the step's time.  Each kernel here does one concern's arithmetic in one
compiled loop, in the numpy code's order (docs/environment.md, "Compiled kernels"):

``greedy_picks``
    greedy RED's what-if table and its first best per row (``red._GreedyTable``), from
    ``_what_if`` = ``_resp_one`` + ``_danger_one``.
``danger_sums``, ``team_owners``, ``responsible_values``, ``protected_values``
    the threat term, the nearest teammates of each cell, the ``resp`` what-if and the
    protected values of ``learning.rewards``.
``geometry``, ``first_in_order``
    ``World._geometry``'s occupancy and distances; the fire-target slots.
``channels``, ``observation_vectors``
    the observation stack and windows of ``raw_env._observations``.

Exactness: the per-drone definitions (tests/learning/oracle_v1) sum with ``np.sum``, which is
numpy's pairwise summation; ``pairwise_sum`` below replays it (numpy's
``@TYPE@_pairwise_sum`` in ``loops_utils.h.src``: one running sum below 8 elements, eight
running sums over blocks of 8 up to 128, combined as ((0+1)+(2+3))+((4+5)+(6+7)) and the
rest added one by one, the sum of two halves above).  Only +, -, *, /, sqrt and comparisons
run compiled (IEEE-exact in any order-preserving code; numba compiles without fastmath, so LLVM
neither reassociates nor contracts into FMAs); the one transcendental of the threat term,
``exp``, is evaluated by numpy before the kernel, and ``** xi`` is the identity at the
default ``xi = 1`` (numpy's ``x ** 1.0`` is a copy) -- any other ``xi`` keeps the numpy path.

numba is optional: without it (or with ``GUARDIAN_NUMBA=0`` in the environment) ``ENABLED``
is False and the callers (rewards, red, world, env) keep their numpy code, the reference
(tests/learning/test_kernels.py checks that the two agree bit for bit).  numba itself is
imported on the first kernel call, not with this module (its import was ~0.19 s of the 0.3 s
``import learning.world``, paid by every process that imports ``learning``, also those that
never step a world or run with ``GUARDIAN_NUMBA=0``): until then each kernel is a stub that,
when called, njits every kernel of the module together (they call one another in nopython
code, so each must find the others' dispatchers among its globals) and hands over.  The
kernels are compiled on first use and cached on disk (``cache=True``: ``__pycache__`` beside
this file, or numba's user-wide cache directory where that is read-only, or
``NUMBA_CACHE_DIR``); where no cache can be written they are compiled in memory each process.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import warnings

import numpy as np


def _numba_installed() -> bool:
    """Whether numba can be imported, without importing it (``sys.modules["numba"] = None``,
    the tests' way of hiding it, counts as absent)."""
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


ENABLED = _numba_installed() and os.environ.get("GUARDIAN_NUMBA", "1") != "0"

_KERNELS: dict[str, object] = {}  # name -> the Python function, njitted together on first use


def _compiled(fn):
    """A stub for the kernel ``fn``: its first call njits every kernel (``_njit_all``) and
    calls the compiled one; the module's attribute is the dispatcher from then on, so the
    callers (``kernels.NAME(...)``) no longer pass through the stub."""
    _KERNELS[fn.__name__] = fn

    @functools.wraps(fn)
    def first_call(*args):
        return _njit_all()[fn.__name__](*args)

    return first_call


@functools.cache
def _njit_all() -> dict[str, object]:
    """Import numba and njit every kernel, putting the dispatchers in the module's globals
    before any is compiled (numba compiles lazily, on a dispatcher's first call, and reads the
    kernels a kernel calls from those globals then)."""
    import numba

    dispatchers = {name: _njit(numba, fn) for name, fn in _KERNELS.items()}
    globals().update(dispatchers)
    return dispatchers


def _njit(numba, fn):
    """``numba.njit(cache=True)`` where a cache can be located, else without the cache."""
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # no writable cache location ("cannot cache function ...")
        warnings.warn(f"numba cannot cache {fn.__name__}; compiling it in each process",
                      RuntimeWarning, stacklevel=3)
        return numba.njit(nogil=True)(fn)


@_compiled
def _block_sum(a, start, n):
    """numpy's pairwise float64 sum of ``a[start:start + n]`` for ``n <= 128``."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    while i < n - n % 8:
        b = start + i
        r0 += a[b]
        r1 += a[b + 1]
        r2 += a[b + 2]
        r3 += a[b + 3]
        r4 += a[b + 4]
        r5 += a[b + 5]
        r6 += a[b + 6]
        r7 += a[b + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@_compiled
def _pairwise_sum(a, start, n):
    """numpy's pairwise float64 sum of ``a[start:start + n]`` (see the module docstring):
    above 128 elements the sum of two halves, the first a multiple of 8, evaluated with
    an explicit stack (a recursive function loaded from numba's cache crashes)."""
    if n <= 128:
        return _block_sum(a, start, n)
    # tasks (start, length, combine?) in post-order; partial sums on their own stack
    task_start = np.empty(128, dtype=np.int64)
    task_len = np.empty(128, dtype=np.int64)
    task_combine = np.empty(128, dtype=np.bool_)
    partial = np.empty(128)
    tasks, sums = 1, 0
    task_start[0], task_len[0], task_combine[0] = start, n, False
    while tasks:
        tasks -= 1
        s, k = task_start[tasks], task_len[tasks]
        if task_combine[tasks]:
            sums -= 1
            partial[sums - 1] = partial[sums - 1] + partial[sums]
        elif k <= 128:
            partial[sums] = _block_sum(a, s, k)
            sums += 1
        else:
            half = k // 2
            half -= half % 8
            task_combine[tasks] = True  # after both halves: left + right
            task_start[tasks + 1], task_len[tasks + 1], task_combine[tasks + 1] = \
                s + half, k - half, False
            task_start[tasks + 2], task_len[tasks + 2], task_combine[tasks + 2] = \
                s, half, False
            tasks += 3
    return partial[0]


@_compiled
def pairwise_sum(a):
    """``np.sum(a)`` of a 1-D float64 array, bit for bit (the tests' handle on the sum)."""
    return 0.0 + _pairwise_sum(a, 0, a.shape[0])


@_compiled
def _danger_one(values, i0, j0, h, decay, centre, di, dj, reach, euclid, epsilon, v, w):
    """``sum(v * P_attack)`` of one armed RED drone at ``(i0, j0)`` (``danger_sums``'
    row); ``v, w`` scratch arrays as long as the diamond."""
    m, n = values.shape
    count = 0
    for k in range(di.shape[0]):
        if reach[k] > h:
            continue
        i, j = i0 + di[k], j0 + dj[k]
        if i < 0 or i >= m or j < 0 or j >= n:
            continue
        value = values[i, j]
        if di[k] == 0 and dj[k] == 0 and not np.isnan(centre):
            value = centre
        if value > 0:
            v[count] = value
            w[count] = value / (euclid[k] + epsilon)
            count += 1
    total = 0.0 + _pairwise_sum(w, 0, count)
    for k in range(count):
        w[k] = v[k] * (w[k] / total * decay)
    return 0.0 + _pairwise_sum(w, 0, count)


@_compiled
def danger_sums(values, pos, h, decay, armed, centre, di, dj, reach, euclid, epsilon):
    """Per row, ``sum(v * P_attack)`` over the alive cells within Manhattan ``h[row]`` of
    ``pos[row]`` (``rewards.danger_sums`` at ``xi = 1``): ``di, dj`` the diamond's offsets
    in row-major window order (``danger``'s cell order), ``reach`` and ``euclid`` their
    Manhattan and Euclidean lengths; ``decay[row] = 1 - exp(-mu * battery)``; ``centre``
    (NaN: keep) the value of the row's own cell instead of the grid's."""
    out = np.zeros(pos.shape[0])
    v = np.empty(di.shape[0])
    w = np.empty(di.shape[0])
    for row in range(pos.shape[0]):
        if armed[row]:
            out[row] = _danger_one(values, pos[row, 0], pos[row, 1], h[row], decay[row],
                                   centre[row], di, dj, reach, euclid, epsilon, v, w)
    return out


@_compiled
def team_owners(m, n, r, pos, members, level, n_levels, di, dj, n_drones, no_drone):
    """``rewards.team_owners``' three flat grids (padded by ``r``): per cell the smallest
    and second-smallest key ``level * n_drones + index`` of the ``members`` whose view
    (window offsets ``di, dj`` within range, ``level`` their distance ranks) holds it, and
    the nearest one's index (-1: none)."""
    side = n + 2 * r
    size = (m + 2 * r) * side
    first = np.full(size, no_drone, dtype=np.int64)
    second = np.full(size, no_drone, dtype=np.int64)
    who = np.full(size, -1, dtype=np.int64)
    for member in members:
        for k in range(di.shape[0]):
            i, j = pos[member, 0] + di[k], pos[member, 1] + dj[k]
            if i < 0 or i >= m or j < 0 or j >= n:
                continue
            cell = (i + r) * side + j + r
            key = level[k] * n_drones + member
            if key < first[cell]:
                second[cell] = first[cell]
                first[cell] = key
                who[cell] = member
            elif key < second[cell]:
                second[cell] = key
    return first, second, who


@_compiled
def _resp_one(values, r, drone, i0, j0, centre, level, n_drones, first, second, who, contrib):
    """The alive value of the cells ``drone`` would be responsible for from ``(i0, j0)``
    (``responsible_values``' row); ``contrib`` a scratch array of (2r+1)^2."""
    m, n = values.shape
    side = n + 2 * r
    count = 0
    slot = -1
    for oi in range(-r, r + 1):
        for oj in range(-r, r + 1):
            slot += 1
            i, j = i0 + oi, j0 + oj
            if i < 0 or i >= m or j < 0 or j >= n:
                continue
            value = values[i, j]
            if oi == 0 and oj == 0 and not np.isnan(centre):
                value = centre
            if value < 0:  # numpy sums the cells valued >= 0 (-1: outside the grid)
                continue
            mine = False
            if level[slot] >= 0 and value > 0:
                cell = (i + r) * side + j + r
                rival = second[cell] if who[cell] == drone else first[cell]
                mine = level[slot] * n_drones + drone < rival
            contrib[count] = value if mine else 0.0
            count += 1
    return 0.0 + _pairwise_sum(contrib, 0, count)


@_compiled
def responsible_values(values, r, drone, pos, centre, level, n_drones, first, second, who):
    """Per row, the alive value of the cells ``drone[row]`` would be responsible for from
    ``pos[row]`` (``rewards.responsible_values``): ``level`` the distance ranks of the
    (2r+1)^2 window's offsets, row-major (-1 past the view range), ``first, second, who`` the
    team's ``team_owners``; summed over the window's cells inside the grid, in order."""
    out = np.zeros(drone.shape[0])
    contrib = np.empty((2 * r + 1) * (2 * r + 1))
    for row in range(drone.shape[0]):
        out[row] = _resp_one(values, r, drone[row], pos[row, 0], pos[row, 1], centre[row],
                             level, n_drones, first, second, who, contrib)
    return out


@_compiled
def _nearest_cctv(k, fire_range, dc, calive):
    """Index of the nearest alive CCTV within ``fire_range`` of drone ``k`` (the first of
    equals), -1 if none (``red._GreedyTable._nearest_cctv``)."""
    near, best = -1, np.inf
    for c in range(dc.shape[1]):
        if calive[c] and dc[k, c] < best:
            near, best = c, dc[k, c]
    return near if near >= 0 and best <= fire_range else -1


@_compiled
def _what_if(what_if, scratch, i, j, load, centre):
    """``rho * resp`` and ``phi * threat`` of the row's drone at ``(i, j)`` with payload
    ``load`` and the battery after the drain (``red._GreedyTable._parts``' row)."""
    values, r, k, level, n_drones, owners, after, h, decay, di, dj, reach, euclid, epsilon, \
        rho, phi = what_if
    v, w, contrib = scratch
    first, second, who = owners
    resp = _resp_one(values, r, k, i, j, centre, level, n_drones, first, second, who, contrib)
    threat = 0.0
    if after > 0 and load > 0:
        threat = _danger_one(values, i, j, h, decay, centre, di, dj, reach, euclid, epsilon, v, w)
    return rho * resp, phi * threat


@_compiled
def greedy_picks(world_arrays, rows, coefficients, owners_blue, owners_red, geometry):
    """``red._GreedyTable.best`` of every row: the first best of the columns noop, the four
    moves, the shots at hostile drones in range (nearest first, ties by index), the shot at
    the nearest CCTV, the shot at the own cell, every score summed as the table sums it.
    Returns per row the column kind (0 noop, 1-4 ``DIRECTIONS``, 5 fire at a drone, 6 at a
    CCTV, 7 at the own cell), the target (a drone or CCTV index, -1 otherwise) and the
    score (the row's maximum).

    ``world_arrays``: values, occupancy, per-team occupancy, opponents-only stacking, the
    distance matrices drone-drone and drone-CCTV, alive flags, teams, batteries and costs of
    every drone, CCTV alive flags.  ``rows``: drone index, position, team, payload, battery
    after the drain, danger horizon, ``1 - exp(-mu * battery after)``, fire range.
    ``coefficients``: p_hit, alpha, zeta * kappa, omega, rho, phi, epsilon, hit damage,
    drain.  ``owners_*``: ``team_owners`` of each team.  ``geometry``: view range, window
    distance levels (-1 past the view), drone count, the danger diamond's offsets and their
    Manhattan and Euclidean lengths."""
    values, occ, occ_team, opponents, dd, dc, alive, team_of, battery_of, cost_of, calive = \
        world_arrays
    drone, pos, team, payload, after, h, decay, fire_range = rows
    p_hit, alpha, zeta_kappa, omega, rho, phi, epsilon, hit_damage, drain = coefficients
    r, level, n_drones, di, dj, reach, euclid = geometry
    m, n = values.shape
    kind = np.zeros(drone.shape[0], dtype=np.int64)
    target = np.full(drone.shape[0], -1, dtype=np.int64)
    scores = np.empty(drone.shape[0])
    v, w = np.empty(di.shape[0]), np.empty(di.shape[0])
    contrib = np.empty((2 * r + 1) * (2 * r + 1))
    moves = ((-1, 0), (1, 0), (0, -1), (0, 1))  # DIRECTIONS order
    shot = 0.0 - zeta_kappa
    for row in range(drone.shape[0]):
        k, i0, j0 = drone[row], pos[row, 0], pos[row, 1]
        owners = owners_blue if team[row] == 1 else owners_red
        armed = payload[row] > 0
        scratch = (v, w, contrib)
        what_if = (values, r, k, level, n_drones, owners, after[row], h[row], decay[row], di, dj,
                   reach, euclid, epsilon, rho, phi)

        stay_resp, stay_threat = _what_if(what_if, scratch, i0, j0, payload[row], np.nan)
        best = (0.0 + stay_resp) + stay_threat
        for c in range(4):
            i, j = i0 + moves[c][0], j0 + moves[c][1]
            if i < 0 or i >= m or j < 0 or j >= n:
                continue
            if (occ_team[team[row], i, j] if opponents else occ[i, j]) != 0:
                continue
            resp, threat = _what_if(what_if, scratch, i, j, payload[row], np.nan)
            score = (0.0 + resp) + threat
            if score > best:
                best, kind[row] = score, 1 + c
        scores[row] = best
        if not armed:
            continue
        spent_threat = stay_threat if payload[row] - 1 > 0 else 0.0
        best_drone, best_dist, victim = -np.inf, np.inf, -1
        for e in range(dd.shape[1]):
            if not alive[e] or team_of[e] == team[row] or dd[k, e] > fire_range[row]:
                continue
            gain = shot
            if battery_of[e] - hit_damage - drain <= 0:
                gain = shot + p_hit * alpha * cost_of[e]
            score = (gain + stay_resp) + spent_threat
            if score > best_drone or (score == best_drone and dd[k, e] < best_dist):
                best_drone, best_dist, victim = score, dd[k, e], e
        if best_drone > best:
            best, kind[row], target[row] = best_drone, 5, victim
        cam = _nearest_cctv(k, fire_range[row], dc, calive) if team[row] != 1 else -1
        if cam >= 0:
            score = (shot + stay_resp) + spent_threat
            if score > best:
                best, kind[row], target[row] = score, 6, cam
        here = values[i0, j0]
        if here > 0:
            centre = here * (1.0 - p_hit)
            resp, threat = _what_if(what_if, scratch, i0, j0, payload[row] - 1, centre)
            score = ((shot + p_hit * omega * here) + resp) + threat
            if score > best:
                best, kind[row], target[row] = score, 7, -1
        scores[row] = best
    return kind, target, scores


METRICS = {"chebyshev": 0, "manhattan": 1, "euclidean": 2}


@_compiled
def _distance(a0, a1, b0, b1, metric):
    """``world.distance`` of two cells (float64; ``metric`` a ``METRICS`` code)."""
    d0, d1 = abs(float(a0) - float(b0)), abs(float(a1) - float(b1))
    if metric == 0:
        return max(d0, d1)
    if metric == 1:
        return d0 + d1
    return np.sqrt(d0 * d0 + d1 * d1)


@_compiled
def geometry(m, n, pos, alive, team, cpos, metric):
    """``World._geometry``'s occupancy (index + 1 of the last alive drone in each cell),
    per-team occupancy counts and the drone-drone and drone-CCTV distance matrices."""
    drones, cams = pos.shape[0], cpos.shape[0]
    occ = np.zeros((m, n), dtype=np.int32)
    occ_team = np.zeros((3, m, n), dtype=np.int32)
    dd = np.empty((drones, drones))
    dc = np.empty((drones, cams))
    for a in range(drones):
        if alive[a]:
            occ[pos[a, 0], pos[a, 1]] = a + 1
            occ_team[team[a], pos[a, 0], pos[a, 1]] += 1
        for b in range(drones):
            dd[a, b] = _distance(pos[a, 0], pos[a, 1], pos[b, 0], pos[b, 1], metric)
        for c in range(cams):
            dc[a, c] = _distance(pos[a, 0], pos[a, 1], cpos[c, 0], cpos[c, 1], metric)
    return occ, occ_team, dd, dc


@_compiled
def observation_vectors(channels, pos, red, view_mask, own):
    """``raw_env._observations``' vectors: per agent the (C, win, win) window of the padded
    ``channels`` at its cell (``pos``: grid cells, the windows' corners in the padded
    stack), own team / enemy channels 3 and 4 swapped for a RED observer, the entity
    channels (3-5, 7-8) zero past the view range, then its ``own`` features (float32)."""
    n_channels = channels.shape[0]
    win = view_mask.shape[0]
    area = win * win
    agents = pos.shape[0]
    out = np.empty((agents, n_channels * area + own.shape[1]), dtype=np.float32)
    for a in range(agents):
        i0, j0 = pos[a, 0], pos[a, 1]
        for c in range(n_channels):
            source = c
            if red[a] and c == 3:
                source = 4
            elif red[a] and c == 4:
                source = 3
            entity = 3 <= c <= 5 or c == 7 or c == 8
            base = c * area
            for i in range(win):
                for j in range(win):
                    value = channels[source, i0 + i, j0 + j]
                    if entity and not view_mask[i, j]:
                        value = np.float32(0.0)
                    out[a, base + i * win + j] = value
        for f in range(own.shape[1]):
            out[a, n_channels * area + f] = own[a, f]
    return out


@_compiled
def protected_values(values, r, owners_blue, owners_red, n_drones):
    """Per drone, the alive value of the cells it is responsible for: ``np.bincount`` of
    each team's ``team_owners`` owner grid (padded by ``r``) weighted by the alive cell
    values, the cells added one after the other in row-major order, as bincount adds."""
    m, n = values.shape
    side = n + 2 * r
    out = np.zeros(n_drones)
    for who in (owners_blue, owners_red):
        for i in range(m):
            for j in range(n):
                k = who[(i + r) * side + j + r]
                if k >= 0 and values[i, j] > 0:
                    out[k] += values[i, j]
    return out


@_compiled
def channels(values, civilian, r, pos, team, battery, payload, cams, v_max, full_battery,
             full_payload):
    """``raw_env._channels``: the padded (9, M + 2r, N + 2r) float32 stack from the alive
    drones (``pos``, ``team``, ``battery``, ``payload`` in drone order: where two share a
    cell the last one's battery and payload are seen) and alive cameras ``cams``; a full
    battery or payload of 0 gives channel 7 or 8 zero."""
    m, n = values.shape
    ch = np.zeros((9, m + 2 * r, n + 2 * r), dtype=np.float32)
    ch[6] = 1.0
    for i in range(m):
        for j in range(n):
            ch[0, r + i, r + j] = min(max(values[i, j] / v_max, 0.0), 1.0)
            ch[1, r + i, r + j] = 1.0 if civilian[i, j] else 0.0
            ch[2, r + i, r + j] = 1.0 if values[i, j] > 0 else 0.0
            ch[6, r + i, r + j] = 0.0
    for a in range(pos.shape[0]):
        i, j = pos[a, 0] + r, pos[a, 1] + r
        ch[3 if team[a] == 1 else 4, i, j] = 1.0
        ch[7, i, j] = min(max(battery[a] / full_battery, 0.0), 1.0) if full_battery > 0 else 0.0
        ch[8, i, j] = payload[a] / full_payload if full_payload > 0 else 0.0
    for c in range(cams.shape[0]):
        ch[5, cams[c, 0] + r, cams[c, 1] + r] = 1.0
    return ch


@_compiled
def first_in_order(dist, within, width):
    """Per row, the first ``width`` columns where ``within`` holds by increasing ``dist``,
    ties by column, -1 past the last (``world._first_in_order``: an insertion into a
    short sorted list instead of a stable argsort of the row)."""
    out = np.full((dist.shape[0], width), -1, dtype=np.int64)
    if width == 0:
        return out
    best = np.empty(width)
    for row in range(dist.shape[0]):
        found = 0
        for col in range(dist.shape[1]):
            if not within[row, col]:
                continue
            d = dist[row, col]
            if found == width and d >= best[width - 1]:
                continue  # not nearer than the last kept: a later column loses the tie
            slot = min(found, width - 1)
            while slot > 0 and best[slot - 1] > d:
                best[slot] = best[slot - 1]
                out[row, slot] = out[row, slot - 1]
                slot -= 1
            best[slot] = d
            out[row, slot] = col
            found = min(found + 1, width)
    return out
