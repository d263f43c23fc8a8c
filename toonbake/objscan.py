"""The compiled half of :func:`toonbake.fastload.read_obj`: one scan over
an OBJ file's bytes that finds its lines, parses its indices and the
numbers it can parse exactly (see :mod:`toonbake.fastload`), and leaves
the rest to numpy. Kept apart so that reading a PLY does not import numba.
"""

from __future__ import annotations

import math

import numpy as np

from toonbake.jit import kernel

#: Line kinds of the scanner (its marks and slow numbers say which).
KIND_V, KIND_VT, KIND_VN, KIND_F, KIND_O, KIND_G, KIND_MTL = range(7)

#: 10**k for k in 0..22: all exactly representable as float64.
POW10 = np.array([10.0**k for k in range(23)], dtype=np.float64)


_LOW32 = np.uint64(0xFFFFFFFF)
_HIDDEN = 1 << 52


@kernel
def _mul64(a, b):
    """The 128-bit product of two uint64: (high, low) words."""
    a0, a1 = a & _LOW32, a >> np.uint64(32)
    b0, b1 = b & _LOW32, b >> np.uint64(32)
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> np.uint64(32)) + (p01 & _LOW32) + (p10 & _LOW32)
    low = (p00 & _LOW32) | (mid << np.uint64(32))
    high = p11 + (p01 >> np.uint64(32)) + (p10 >> np.uint64(32)) + (mid >> np.uint64(32))
    return high, low


@kernel
def _compare_shifted(m, shift, q_high, q_low):
    """Sign of (m << shift) - q for uint64 m, 1 <= shift, q a 128-bit
    (high, low); 2 when m << shift does not fit in 128 bits."""
    bits = 0
    x = m
    while x:
        x >>= np.uint64(1)
        bits += 1
    if bits + shift > 128:
        return 2
    if shift >= 64:
        high, low = m << np.uint64(shift - 64), np.uint64(0)
    else:
        high, low = m >> np.uint64(64 - shift), m << np.uint64(shift)
    if high != q_high:
        return 1 if high > q_high else -1
    if low != q_low:
        return 1 if low > q_low else -1
    return 0


@kernel
def decimal(mant, sig, e10, pow10):
    """(exact, value): the float64 nearest to ``mant * 10**e10`` (ties to
    even, as strtod), or exact False when this cannot say for sure (numpy
    then parses the token).

    Up to 15 digits with a power of ten within 1e22: one IEEE operation on
    two exact doubles, correctly rounded (Clinger's fast path). 16 to 18
    digits over 10**1 to 10**19 (what ``repr`` writes for coordinates
    between about 1e-4 and 1e3): a first guess ``M * 2**E`` one ulp or so
    away, moved until the decimal lies between its two midpoints, each
    comparison ``mant * 2**(1-E)`` against ``(2M+-1) * 10**d`` done exactly
    in 128-bit integers.
    """
    if mant == 0:
        return True, 0.0
    if sig <= 15 and -22 <= e10 <= 22:
        if e10 >= 0:
            return True, np.float64(mant) * pow10[e10]
        return True, np.float64(mant) / pow10[-e10]
    if sig > 18 or e10 >= 0 or e10 < -19:
        return False, 0.0
    d = -e10
    p = np.uint64(1)
    for _ in range(d):
        p *= np.uint64(10)
    m = np.uint64(mant)
    f, k = math.frexp(np.float64(mant) / pow10[d])
    big = np.int64(f * 9007199254740992.0)  # f * 2**53: the 53-bit significand
    e = k - 53
    for _ in range(4):
        if big < _HIDDEN or big >= 2 * _HIDDEN or 1 - e < 1:
            return False, 0.0
        if big == _HIDDEN:
            return False, 0.0  # the lower neighbour is finer-spaced: leave it to numpy
        up_h, up_l = _mul64(np.uint64(2 * big + 1), p)
        c = _compare_shifted(m, 1 - e, up_h, up_l)
        if c == 2:
            return False, 0.0
        if c > 0 or (c == 0 and big % 2 == 1):
            big += 1
            if big == 2 * _HIDDEN:
                big, e = _HIDDEN, e + 1
            continue
        if c == 0:
            return True, math.ldexp(np.float64(big), e)
        dn_h, dn_l = _mul64(np.uint64(2 * big - 1), p)
        c = _compare_shifted(m, 1 - e, dn_h, dn_l)
        if c < 0 or (c == 0 and big % 2 == 1):
            big -= 1
            continue
        return True, math.ldexp(np.float64(big), e)
    return False, 0.0


@kernel
def scan(
    data,
    fill,
    counts,
    cols,
    v,
    vt,
    vn,
    slow_at,
    slow_to,
    corner_v,
    corner_t,
    corner_n,
    face_len,
    marks_at,
    marks_faces,
    marks_kind,
    pow10,
):
    """Scan OBJ text once. With ``fill`` False only count (``counts``:
    v, vt, vn, faces, corners, marks, and numbers as an upper bound of
    the slow ones, which are counted exactly while filling; ``cols``: the row lengths
    of v, vt, vn and the corner form, -2 when they differ); with ``fill``
    True also write the arrays sized from the counts. Returns 0, or the
    byte offset + 1 of the first thing it does not take on, negated."""
    n = len(data)
    i = 0
    nv = nvt = nvn = nf = nc = nm = ns = 0
    while i < n:
        c = data[i]
        line = i
        if c == 10 or c == 32 or c == 9 or c == 13:
            # blank or whitespace-only line; an indented one is not the fast path's
            while i < n and (data[i] == 32 or data[i] == 9 or (data[i] == 13 and i + 1 < n and data[i + 1] == 10)):
                i += 1
            if i < n and data[i] != 10:
                return -(line + 1)
            i += 1
            continue
        if c == 35:  # '#': a comment, any bytes
            while i < n and data[i] != 10:
                i += 1
            continue
        # keyword
        j = i
        while j < n and data[j] != 32 and data[j] != 10 and data[j] != 9 and data[j] != 13:
            j += 1
        klen = j - i
        kind = -9
        if klen == 1 and data[i] == 118:
            kind = KIND_V
        elif klen == 2 and data[i] == 118 and data[i + 1] == 116:
            kind = KIND_VT
        elif klen == 2 and data[i] == 118 and data[i + 1] == 110:
            kind = KIND_VN
        elif klen == 1 and data[i] == 102:
            kind = KIND_F
        elif klen == 1 and data[i] == 111:
            kind = KIND_O
        elif klen == 1 and data[i] == 103:
            kind = KIND_G
        elif (
            klen == 6
            and data[i] == 117
            and data[i + 1] == 115
            and data[i + 2] == 101
            and data[i + 3] == 109
            and data[i + 4] == 116
            and data[i + 5] == 108
        ):
            kind = KIND_MTL  # usemtl
        elif klen == 1 and data[i] == 115:
            kind = 10  # s: smoothing group, ignored
        elif (
            klen == 6
            and data[i] == 109
            and data[i + 1] == 116
            and data[i + 2] == 108
            and data[i + 3] == 108
            and data[i + 4] == 105
            and data[i + 5] == 98
        ):
            kind = 10  # mtllib: read by the colour code, not here
        if kind == -9 or j >= n or data[j] != 32:
            return -(line + 1)
        i = j
        if kind == 10 or kind == KIND_O or kind == KIND_G or kind == KIND_MTL:
            end = i
            while end < n and data[end] != 10:
                b = data[end]
                if b >= 128 or (b == 13 and end + 1 < n and data[end + 1] != 10) or (b == 13 and end + 1 == n):
                    return -(line + 1)
                end += 1
            if kind != 10:
                if fill:
                    marks_at[nm] = line
                    marks_faces[nm] = nf
                    marks_kind[nm] = kind
                nm += 1
            i = end
            continue
        if kind == KIND_F:
            count = 0
            form = 0
            while True:
                while i < n and (data[i] == 32 or data[i] == 9):
                    i += 1
                if i >= n or data[i] == 10 or (data[i] == 13 and i + 1 < n and data[i + 1] == 10):
                    break
                # a corner: int [/ [int] [/ int]]
                vals0 = 0
                vals1 = 0
                vals2 = 0
                has1 = False
                has2 = False
                slashes = 0
                for part in range(3):
                    if part > 0:
                        if i < n and data[i] == 47:
                            i += 1
                            slashes += 1
                        else:
                            break
                    neg = False
                    if i < n and data[i] == 45:
                        neg = True
                        i += 1
                    digits = 0
                    x = 0
                    while i < n and 48 <= data[i] <= 57:
                        x = x * 10 + (data[i] - 48)
                        digits += 1
                        i += 1
                    if digits == 0:
                        if part == 1 and not neg and i < n and data[i] == 47:
                            continue  # a//c
                        return -(line + 1)
                    if digits > 15 or x == 0:
                        return -(line + 1)
                    # trimesh: positive indices shift to 0-based, negative ones stay
                    x = -x if neg else x - 1
                    if part == 0:
                        vals0 = x
                    elif part == 1:
                        vals1 = x
                        has1 = True
                    else:
                        vals2 = x
                        has2 = True
                if i < n and not (data[i] == 32 or data[i] == 9 or data[i] == 10 or data[i] == 13):
                    return -(line + 1)
                if slashes == 0:
                    f = 1
                elif slashes == 1 and has1:
                    f = 2
                elif slashes == 2 and has2 and not has1:
                    f = 3
                elif slashes == 2 and has1 and has2:
                    f = 4
                else:
                    return -(line + 1)
                if form == 0:
                    form = f
                elif form != f:
                    return -(line + 1)
                if fill:
                    corner_v[nc] = vals0
                    corner_t[nc] = vals1
                    corner_n[nc] = vals2
                nc += 1
                count += 1
            if cols[3] == 0:
                cols[3] = form
            elif cols[3] != form:
                return -(line + 1)
            if fill:
                face_len[nf] = count
            nf += 1
            if i < n and data[i] == 13:
                i += 1
            continue
        # v, vt, vn: numbers
        count = 0
        row = nv if kind == KIND_V else nvt if kind == KIND_VT else nvn
        width = cols[kind]
        while True:
            while i < n and (data[i] == 32 or data[i] == 9):
                i += 1
            if i >= n or data[i] == 10 or (data[i] == 13 and i + 1 < n and data[i + 1] == 10):
                break
            start = i
            neg = False
            if data[i] == 45 or data[i] == 43:
                neg = data[i] == 45
                i += 1
            mant = 0
            sig = 0
            digits = 0
            while i < n and 48 <= data[i] <= 57:
                if mant != 0 or data[i] != 48:
                    sig += 1
                    if sig <= 18:
                        mant = mant * 10 + (data[i] - 48)
                digits += 1
                i += 1
            scale = 0
            if i < n and data[i] == 46:
                i += 1
                while i < n and 48 <= data[i] <= 57:
                    if mant != 0 or data[i] != 48:
                        sig += 1
                        if sig <= 18:
                            mant = mant * 10 + (data[i] - 48)
                    if sig <= 18:
                        scale -= 1
                    digits += 1
                    i += 1
            if digits == 0:
                return -(line + 1)
            exp = 0
            if i < n and (data[i] == 101 or data[i] == 69):
                i += 1
                eneg = False
                if i < n and (data[i] == 45 or data[i] == 43):
                    eneg = data[i] == 45
                    i += 1
                edigits = 0
                while i < n and 48 <= data[i] <= 57:
                    if edigits < 6:
                        exp = exp * 10 + (data[i] - 48)
                    edigits += 1
                    i += 1
                if edigits == 0 or edigits >= 6:
                    return -(line + 1)
                if eneg:
                    exp = -exp
            if i < n and not (data[i] == 32 or data[i] == 9 or data[i] == 10 or data[i] == 13):
                return -(line + 1)
            e10 = exp + scale
            # Counting, every number is a possible slow one (an upper bound
            # to size the slow arrays with): the exact parse runs once.
            fast, value = decimal(mant, sig, e10, pow10) if fill else (False, 0.0)
            if fill and count < width:
                at = row * width + count
                if fast:
                    if neg:
                        value = -value
                    if kind == KIND_V:
                        v[at] = value
                    elif kind == KIND_VT:
                        vt[at] = value
                    else:
                        vn[at] = value
                else:
                    slow_at[ns] = start
                    slow_to[ns] = kind * (1 << 40) + at
            if not fast:
                ns += 1
            count += 1
        if cols[kind] == 0:
            cols[kind] = count
        elif cols[kind] != count:
            return -(line + 1)
        if kind == KIND_V:
            nv += 1
        elif kind == KIND_VT:
            nvt += 1
        else:
            nvn += 1
        if i < n and data[i] == 13:
            i += 1
    counts[0] = nv
    counts[1] = nvt
    counts[2] = nvn
    counts[3] = nf
    counts[4] = nc
    counts[5] = nm
    counts[6] = ns
    return 0


@kernel
def slow_text(data, slow_at):
    """The slow numbers' bytes, space-separated, for numpy to parse."""
    total = 0
    for k in range(len(slow_at)):
        i = slow_at[k]
        while i < len(data) and not (data[i] == 32 or data[i] == 9 or data[i] == 10 or data[i] == 13):
            i += 1
        total += i - slow_at[k] + 1
    out = np.empty(total, dtype=np.uint8)
    o = 0
    for k in range(len(slow_at)):
        i = slow_at[k]
        while i < len(data) and not (data[i] == 32 or data[i] == 9 or data[i] == 10 or data[i] == 13):
            out[o] = data[i]
            o += 1
            i += 1
        out[o] = 32
        o += 1
    return out
