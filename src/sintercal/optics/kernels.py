"""Numba kernels of the doublet ray tracer (SI units; positions in metres, energies as fractions).

Two transport schemes share the optics (Fresnel, Snell, Beer–Lambert, crediting):

* ``exact``: analytic ray–sphere intersections on the union of the two spheres, so each surface event
  is found exactly and the absorbed energy is integrated exactly along each chord.
* ``marching``: the reference's fixed steps; a surface is noticed only when the end of a (sub-)step
  lies in a different medium from its start, which skips thin slivers as the original does. The
  reference's bugs (nearest exit at the neck ridge, stale medium flag, weak branch dying in air
  credited as absorbed, bounding-box clipping) are not reproduced.

Per seed ray the kernels return ``[absorbed in particle 1, absorbed in particle 2, escaped,
cut off in air, cut off inside]``; "cut off inside" is the residue of branches that fell below the
threshold inside the polymer, which (as in the reference) is credited to the particle and is already
included in the first two columns. Row sums of columns 0–3 equal the seed energy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Columns of the per-ray output.
P1, P2, ESCAPED, CUT_AIR, CUT_INSIDE = 0, 1, 2, 3, 4
N_OUT = 5
#: Diagnostics: [anomalies (inconsistent geometry, should be 0), stack overflows, event cap hits, events]
N_DIAG = 4

METHOD_EXACT, METHOD_MARCHING = 0, 1
_STACK = 512
_MAX_EVENTS = 200_000  # per seed ray; guards non-absorbing (μ = 0) TIR loops


@njit(cache=True)
def fresnel_unpolarised(cos_i, n1, n2):
    """Unpolarised Fresnel reflectance and transmission cosine for a ray going from n1 into n2.

    Parameters
    ----------
    cos_i : float
        Cosine of the angle of incidence (clipped to [0, 1]).
    n1, n2 : float
        Refractive indices of the incident and transmitting media.

    Returns
    -------
    (float, float)
        Reflectance ``R = (Rs + Rp)/2`` in [0, 1] and ``cos_t``; ``R = 1`` and ``cos_t = 0`` under
        total internal reflection, including exactly at the critical angle (no NaN).
    """
    c = min(max(cos_i, 0.0), 1.0)
    eta = n1 / n2
    sin_t2 = eta * eta * (1.0 - c * c)
    if sin_t2 >= 1.0:
        return 1.0, 0.0
    ct = math.sqrt(1.0 - sin_t2)
    rs = (n1 * c - n2 * ct) / (n1 * c + n2 * ct)
    rp = (n1 * ct - n2 * c) / (n1 * ct + n2 * c)
    return 0.5 * (rs * rs + rp * rp), ct


@njit(cache=True)
def _roots(p, k, c, a):
    """Line parameters (t_in, t_out) where ``p + t k`` meets the sphere; ok=False for a miss/graze."""
    ox, oy, oz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    b = ox * k[0] + oy * k[1] + oz * k[2]
    cc = ox * ox + oy * oy + oz * oz - a * a
    disc = b * b - cc
    if disc <= 0.0:
        return False, 0.0, 0.0
    s = math.sqrt(disc)
    return True, -b - s, -b + s


@njit(cache=True)
def _credit(p, amount, centres, a, acc):
    """Credit ``amount`` to the particle(s) containing ``p`` (half each where both do).

    On a surface (or after round-off) the sphere with the nearest surface is credited, so no energy
    leaves the ledger.
    """
    d0 = math.sqrt((p[0] - centres[0, 0]) ** 2 + (p[1] - centres[0, 1]) ** 2 + (p[2] - centres[0, 2]) ** 2) - a
    d1 = math.sqrt((p[0] - centres[1, 0]) ** 2 + (p[1] - centres[1, 1]) ** 2 + (p[2] - centres[1, 2]) ** 2) - a
    if (d0 < 0.0 and d1 < 0.0) or d0 == d1:  # lens, or coincident spheres (r = 1): equal split
        acc[P1] += 0.5 * amount
        acc[P2] += 0.5 * amount
    elif d0 < d1:
        acc[P1] += amount
    else:
        acc[P2] += amount


@njit(cache=True)
def _inside(p, centres, a):
    for i in range(2):
        dx, dy, dz = p[0] - centres[i, 0], p[1] - centres[i, 1], p[2] - centres[i, 2]
        if dx * dx + dy * dy + dz * dz < a * a:
            return True
    return False


@njit(cache=True)
def _in_both(p, centres, a):
    for i in range(2):
        dx, dy, dz = p[0] - centres[i, 0], p[1] - centres[i, 1], p[2] - centres[i, 2]
        if dx * dx + dy * dy + dz * dz >= a * a:
            return False
    return True


@njit(cache=True)
def _first_entry(p, k, centres, a, eps):
    """Nearest entry into the union from air: (t, sphere index) or (inf, -1)."""
    best, hit = np.inf, -1
    for i in range(2):
        ok, t0, _ = _roots(p, k, centres[i], a)
        if ok and t0 > eps and t0 < best:
            best, hit = t0, i
    return best, hit


@njit(cache=True)
def _union_exit(p, k, centres, a, eps):
    """Exit from the union body along ``p + t k``: the end of the connected chord containing t = 0+.

    The boundary of the union is the *farther* of the two sphere exits where the chords overlap
    (fixing the reference's nearest-intersection choice at the neck ridge). Returns
    ``(t_exit, sphere index, lo0, hi0, lo1, hi1)`` with the chord intervals for crediting;
    sphere index −1 signals an inconsistent state (the ray is not inside).
    """
    ok0, lo0, hi0 = _roots(p, k, centres[0], a)
    ok1, lo1, hi1 = _roots(p, k, centres[1], a)
    if not ok0:
        lo0, hi0 = np.inf, -np.inf
    if not ok1:
        lo1, hi1 = np.inf, -np.inf
    t_exit, sph = -1.0, -1
    if lo0 < eps and hi0 > eps:
        t_exit, sph = hi0, 0
    if lo1 < eps and hi1 > eps and hi1 > t_exit:
        t_exit, sph = hi1, 1
    if sph >= 0:
        for _ in range(2):  # extend through the other sphere's chord while the chords overlap
            if lo0 < t_exit and hi0 > t_exit:
                t_exit, sph = hi0, 0
            if lo1 < t_exit and hi1 > t_exit:
                t_exit, sph = hi1, 1
    return t_exit, sph, lo0, hi0, lo1, hi1


@njit(cache=True)
def _absorb_chord(e, mu, t_end, lo0, hi0, lo1, hi1, acc):
    """Beer–Lambert absorption along [0, t_end] credited by exact sphere membership.

    The chord is cut at the sphere boundaries; each piece absorbs ``e (exp(−μu) − exp(−μv))`` and is
    credited to the sphere(s) containing its midpoint (half each in the lens-shaped overlap).
    """
    # breakpoints 0 ≤ c0 ≤ … ≤ c3 ≤ t_end (sorted by hand: no allocation in the hot loop)
    c0 = min(max(lo0, 0.0), t_end)
    c1 = min(max(hi0, 0.0), t_end)
    c2 = min(max(lo1, 0.0), t_end)
    c3 = min(max(hi1, 0.0), t_end)
    if c0 > c1:
        c0, c1 = c1, c0
    if c2 > c3:
        c2, c3 = c3, c2
    if c0 > c2:
        c0, c2 = c2, c0
    if c1 > c3:
        c1, c3 = c3, c1
    if c1 > c2:
        c1, c2 = c2, c1
    for j in range(5):
        if j == 0:
            u, v = 0.0, c0
        elif j == 1:
            u, v = c0, c1
        elif j == 2:
            u, v = c1, c2
        elif j == 3:
            u, v = c2, c3
        else:
            u, v = c3, t_end
        if v <= u:
            continue
        m = 0.5 * (u + v)
        amount = e * (math.exp(-mu * u) - math.exp(-mu * v))
        in0 = lo0 < m < hi0
        in1 = lo1 < m < hi1
        if in0 == in1:  # the lens (or round-off outside both chords): equal split
            acc[P1] += 0.5 * amount
            acc[P2] += 0.5 * amount
        elif in1:
            acc[P2] += amount
        else:
            acc[P1] += amount


@njit(cache=True)
def _refract(k, nrm, cos_i, eta, cos_t, out):
    """Snell refraction of unit ``k`` at a surface with unit normal ``nrm`` facing the incident side."""
    f = eta * cos_i - cos_t
    s = 0.0
    for j in range(3):
        out[j] = eta * k[j] + f * nrm[j]
        s += out[j] * out[j]
    s = math.sqrt(s)
    for j in range(3):
        out[j] /= s


@njit(cache=True)
def _reflect(k, nrm, cos_i, out):
    s = 0.0
    for j in range(3):
        out[j] = k[j] + 2.0 * cos_i * nrm[j]
        s += out[j] * out[j]
    s = math.sqrt(s)
    for j in range(3):
        out[j] /= s


@njit(cache=True)
def _push(stack, top, p, k, e, inside, rem):
    if top >= stack.shape[0]:
        return top, False
    for j in range(3):
        stack[top, j] = p[j]
        stack[top, 3 + j] = k[j]
    stack[top, 6] = e
    stack[top, 7] = 1.0 if inside else 0.0
    stack[top, 8] = rem
    return top + 1, True


@njit(cache=True)
def _cut_at_event_cap(e, stack, top, acc, diag):
    """A ray past the event cap: its energy and every pending branch's go to the cut-off."""
    diag[2] += 1
    acc[CUT_AIR] += e
    for j in range(top):
        acc[CUT_AIR] += stack[j, 6]


@njit(cache=True)
def _pop(stack, top, p, k):
    """Take the last queued branch: fills ``p``, ``k``; returns ``(top, e, inside, rem)``."""
    top -= 1
    for j in range(3):
        p[j] = stack[top, j]
        k[j] = stack[top, 3 + j]
    return top, stack[top, 6], stack[top, 7] > 0.5, stack[top, 8]


@njit(cache=True)
def _spawn_air(stack, top, p, k, e, rem, thr, acc, diag):
    """Queue a branch leaving into air, or book it as cut off if below threshold / stack full."""
    if e >= thr:
        top, ok = _push(stack, top, p, k, e, False, rem)
        if ok:
            return top
        diag[1] += 1
    acc[CUT_AIR] += e
    return top


@njit(cache=True)
def _split(k, nx, ny, nz, n1, n2, kr, kt):
    """Fresnel split of unit ``k`` at a surface whose outward normal is (nx, ny, nz); ``n1`` is the
    index on the incident side. Fills kr, kt; returns ``(R, tir)``."""
    if k[0] * nx + k[1] * ny + k[2] * nz > 0.0:
        nx, ny, nz = -nx, -ny, -nz  # face the incident side
    nrm = (nx, ny, nz)
    cos_i = -(k[0] * nx + k[1] * ny + k[2] * nz)
    cos_i = min(max(cos_i, 0.0), 1.0)
    refl, cos_t = fresnel_unpolarised(cos_i, n1, n2)
    _reflect(k, nrm, cos_i, kr)
    tir = refl >= 1.0
    if not tir:
        _refract(k, nrm, cos_i, n1 / n2, cos_t, kt)
    return refl, tir


@njit(cache=True)
def _surface_event(p, k, centres, a, sph, n_rel, from_inside, blend_h, kr, kt):
    """Fresnel split at a point of sphere ``sph``; fills kr (reflected) and kt (transmitted).

    Returns ``(R, tir)``; ``n_rel`` is the polymer's refractive index (air = 1). With
    ``blend_h > 0`` (marching near the neck ridge) the normal is blended with the other sphere's as
    the reference does: weight ``max(0, 1/2 − d_o/h)`` for the other sphere, ``d_o`` being the point's
    distance outside it, so the ridge is smoothed over half a step; this numerical smoothing vanishes
    as h → 0 and is never used by the exact method. A blended normal is discarded where it would send
    the reflected or transmitted ray to the wrong side of the true surface (the reference then runs
    with an inconsistent medium flag).
    """
    n1, n2 = (n_rel, 1.0) if from_inside else (1.0, n_rel)
    nx, ny, nz = (p[0] - centres[sph, 0]) / a, (p[1] - centres[sph, 1]) / a, (p[2] - centres[sph, 2]) / a
    if blend_h > 0.0:
        o = 1 - sph
        d_o = math.sqrt((p[0] - centres[o, 0]) ** 2 + (p[1] - centres[o, 1]) ** 2
                        + (p[2] - centres[o, 2]) ** 2)
        w_o = max(0.0, 0.5 - (d_o - a) / blend_h)
        if w_o > 0.0:
            bx = (1.0 - w_o) * nx + w_o * (p[0] - centres[o, 0]) / d_o
            by = (1.0 - w_o) * ny + w_o * (p[1] - centres[o, 1]) / d_o
            bz = (1.0 - w_o) * nz + w_o * (p[2] - centres[o, 2]) / d_o
            sb = math.sqrt(bx * bx + by * by + bz * bz)
            bx, by, bz = bx / sb, by / sb, bz / sb
            kb = bx * k[0] + by * k[1] + bz * k[2]
            if kb != 0.0 and (kb > 0.0) == from_inside:  # met from the right side
                refl, tir = _split(k, bx, by, bz, n1, n2, kr, kt)
                # outward sense of the true surface: reflected stays, transmitted crosses
                sr = kr[0] * nx + kr[1] * ny + kr[2] * nz
                st = kt[0] * nx + kt[1] * ny + kt[2] * nz
                if (sr < 0.0) == from_inside and (tir or (st > 0.0) == from_inside):
                    return refl, tir
    return _split(k, nx, ny, nz, n1, n2, kr, kt)


@njit(cache=True)
def _trace_exact(p, k, e, inside, centres, a, n_rel, mu, thr, acc, stack, diag):
    """Trace one seed ray and all its branches with exact intersections."""
    eps = 1e-9 * a
    kr = np.empty(3)
    kt = np.empty(3)
    q = np.empty(3)
    top = 0
    events = 0
    while True:
        events += 1
        if events > _MAX_EVENTS:
            _cut_at_event_cap(e, stack, top, acc, diag)
            break
        done = False
        if not inside:
            if e < thr:
                acc[CUT_AIR] += e
                done = True
            else:
                t_hit, sph = _first_entry(p, k, centres, a, eps)
                t_m = -p[2] / k[2] if k[2] < 0.0 else np.inf
                if sph < 0 and t_m == np.inf:
                    acc[ESCAPED] += e
                    done = True
                elif t_m < t_hit:  # lossless mirror at z = 0
                    for j in range(3):
                        p[j] += t_m * k[j]
                    p[2] = 0.0
                    k[2] = -k[2]
                else:
                    for j in range(3):
                        p[j] += t_hit * k[j]
                    refl, tir = _surface_event(p, k, centres, a, sph, n_rel, False, 0.0, kr, kt)
                    er = e * refl
                    top = _spawn_air(stack, top, p, kr, er, 0.0, thr, acc, diag)
                    e = e - er
                    if tir:  # exact grazing incidence: nothing is transmitted
                        done = True
                    else:
                        for j in range(3):
                            k[j] = kt[j]
                        inside = True
        else:
            t_exit, sph, lo0, hi0, lo1, hi1 = _union_exit(p, k, centres, a, eps)
            if sph < 0:  # should not happen: keep the ledger, credit where it is
                diag[0] += 1
                _credit(p, e, centres, a, acc)
                acc[CUT_INSIDE] += e
                done = True
            else:
                # distance at which the branch falls below the threshold
                if e < thr:
                    s_die = 0.0
                elif mu > 0.0:
                    s_die = math.log(e / thr) / mu
                else:
                    s_die = np.inf
                if s_die < t_exit:
                    _absorb_chord(e, mu, s_die, lo0, hi0, lo1, hi1, acc)
                    rest = e * math.exp(-mu * s_die)
                    tq = max(s_die, min(eps, 0.5 * t_exit))  # a point strictly inside the chord
                    for j in range(3):
                        q[j] = p[j] + tq * k[j]
                    _credit(q, rest, centres, a, acc)
                    acc[CUT_INSIDE] += rest
                    done = True
                else:
                    _absorb_chord(e, mu, t_exit, lo0, hi0, lo1, hi1, acc)
                    e *= math.exp(-mu * t_exit)
                    for j in range(3):
                        p[j] += t_exit * k[j]
                    refl, tir = _surface_event(p, k, centres, a, sph, n_rel, True, 0.0, kr, kt)
                    if not tir:
                        et = e * (1.0 - refl)
                        top = _spawn_air(stack, top, p, kt, et, 0.0, thr, acc, diag)
                        e = e - et
                    for j in range(3):
                        k[j] = kr[j]
        if done:
            if top == 0:
                break
            top, e, inside, _ = _pop(stack, top, p, k)
    diag[3] += events


@njit(cache=True)
def _escaping(p, k, box):
    """True if a ray in air is outside the box and moving away from it (it can never come back)."""
    return ((p[0] < box[0] and k[0] <= 0.0) or (p[0] > box[1] and k[0] >= 0.0)
            or (p[1] < box[2] and k[1] <= 0.0) or (p[1] > box[3] and k[1] >= 0.0)
            or (p[2] > box[4] and k[2] >= 0.0))


@njit(cache=True)
def _trace_marching(p, k, e, inside, centres, a, n_rel, mu, thr, h, box, acc, stack, diag):
    """Trace one seed ray and its branches in steps of length ``h``, detecting media at step ends.

    A step is split into sub-steps at a surface crossing (the rest of the step continues along the new
    direction, as in the reference) and at the mirror; every sub-step end is checked again, so the
    medium flag always matches the true position.
    """
    eps = 1e-9 * a
    tiny = 1e-9 * h
    kr = np.empty(3)
    kt = np.empty(3)
    q = np.empty(3)
    top = 0
    events = 0
    rem = h
    while True:
        events += 1
        done = False
        if events > _MAX_EVENTS:
            _cut_at_event_cap(e, stack, top, acc, diag)
            break
        s = rem
        mirror = False
        if not inside and k[2] < 0.0:
            t_m = -p[2] / k[2]
            if t_m <= s:
                s, mirror = t_m, True
        for j in range(3):
            q[j] = p[j] + s * k[j]
        if mirror:
            q[2] = 0.0
        q_in = _inside(q, centres, a)
        if q_in == inside:
            if inside:
                absorbed = e * (1.0 - math.exp(-mu * s))
                _credit(q, absorbed, centres, a, acc)  # like the reference: at the step end
                e -= absorbed
            for j in range(3):
                p[j] = q[j]
            if mirror:
                k[2] = -k[2]
                rem -= s
                if rem <= tiny:
                    rem = h
            else:
                rem = h
            if e < thr:
                if inside:
                    _credit(p, e, centres, a, acc)
                    acc[CUT_INSIDE] += e
                else:
                    acc[CUT_AIR] += e
                done = True
            elif not inside and _escaping(p, k, box):
                acc[ESCAPED] += e
                done = True
        elif inside:  # left the body during this sub-step: exact exit point on the union
            t_exit, sph, lo0, hi0, lo1, hi1 = _union_exit(p, k, centres, a, eps)
            if sph < 0 or t_exit > s:
                t_exit = min(max(t_exit, 0.0), s)
                if sph < 0:
                    diag[0] += 1
                    sph = 0 if (lo0 <= lo1) else 1
            both = _in_both(p, centres, a)  # the reference blends normals when leaving the lens
            absorbed = e * (1.0 - math.exp(-mu * t_exit))
            tq = 0.5 * t_exit
            for j in range(3):
                q[j] = p[j] + tq * k[j]
            _credit(q, absorbed, centres, a, acc)
            e -= absorbed
            for j in range(3):
                p[j] += t_exit * k[j]
            rem -= t_exit
            if rem <= tiny:
                rem = h
            refl, tir = _surface_event(p, k, centres, a, sph, n_rel, True, h if both else 0.0, kr, kt)
            if not tir:
                et = e * (1.0 - refl)
                top = _spawn_air(stack, top, p, kt, et, rem, thr, acc, diag)
                e -= et
            for j in range(3):
                k[j] = kr[j]
            if e < thr:
                _credit(p, e, centres, a, acc)
                acc[CUT_INSIDE] += e
                done = True
        else:  # entered the body during this sub-step
            t_hit, sph = _first_entry(p, k, centres, a, eps)
            if sph < 0 or t_hit > s + eps:
                diag[0] += 1  # inconsistent: accept the new medium without an interface
                for j in range(3):
                    p[j] = q[j]
                inside = True
                rem = h
            else:
                for j in range(3):
                    p[j] += t_hit * k[j]
                rem -= t_hit
                if rem <= tiny:
                    rem = h
                blend = h if _in_both(q, centres, a) else 0.0  # step end in the lens: near the ridge
                refl, tir = _surface_event(p, k, centres, a, sph, n_rel, False, blend, kr, kt)
                er = e * refl
                top = _spawn_air(stack, top, p, kr, er, rem, thr, acc, diag)
                e -= er
                for j in range(3):
                    k[j] = kt[j]
                inside = True
                if tir:  # exact grazing incidence: nothing is transmitted
                    done = True
                elif e < thr:
                    _credit(p, e, centres, a, acc)
                    acc[CUT_INSIDE] += e
                    done = True
        if done:
            if top == 0:
                break
            top, e, inside, rem = _pop(stack, top, p, k)
    diag[3] += events


@njit(cache=True)
def trace_rays(starts, direction, energies, centres, a, n_rel, mu, thr, method, step, box):
    """Trace seed rays through the doublet.

    Parameters
    ----------
    starts : ndarray (N, 3)
        Seed points in air (metres).
    direction : ndarray (3,)
        Unit direction shared by the seed rays.
    energies : ndarray (N,)
        Seed energies (fractions of the beam energy).
    centres : ndarray (2, 3)
        Sphere centres (metres); both spheres have radius ``a`` (metres).
    n_rel : float
        Refractive index of the polymer (air = 1).
    mu : float
        Attenuation coefficient (1/m).
    thr : float
        Termination threshold on a branch's energy.
    method : int
        ``METHOD_EXACT`` or ``METHOD_MARCHING``.
    step : float
        Marching step length (metres); ignored by the exact method.
    box : ndarray (5,)
        ``[xmin, xmax, ymin, ymax, ztop]`` escape box (marching only).

    Returns
    -------
    out : ndarray (N, 5)
        Per seed ray: absorbed in particle 1, in particle 2, escaped, cut off in air, cut off inside
        (the last already included in the first two).
    diag : ndarray (4,) int64
        Anomalies, stack overflows, event-cap hits, total events.
    """
    n = starts.shape[0]
    out = np.zeros((n, N_OUT))
    diag = np.zeros(N_DIAG, dtype=np.int64)
    stack = np.empty((_STACK, 9))
    p = np.empty(3)
    k = np.empty(3)
    for i in range(n):
        for j in range(3):
            p[j] = starts[i, j]
            k[j] = direction[j]
        if method == METHOD_EXACT:
            _trace_exact(p, k, energies[i], False, centres, a, n_rel, mu, thr, out[i], stack, diag)
        else:
            _trace_marching(p, k, energies[i], False, centres, a, n_rel, mu, thr, step, box, out[i],
                            stack, diag)
    return out, diag
