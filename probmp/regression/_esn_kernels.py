"""Compiled (numba) kernel of the echo-state network's static mode.

:func:`static_eval` evaluates one input; its readable reference is the batched numpy
:meth:`probmp.regression.esn.EchoStateNetwork.evaluate_static` (the same recursion, written
as in the docstring there), and ``tests/test_esn.py`` compares the two on random networks
and inputs — one, two and three blocks of eight columns, with and without the Jacobian.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["row_stride", "static_eval", "static_output"]


@numba.njit(cache=True)
def row_stride(n_in):
    """Row stride of :func:`static_eval`'s state: ``1 + n_in`` padded to a multiple of 8."""
    return 8 * ((n_in + 8) // 8)


@numba.njit(cache=True)
def static_eval(x, M, Mx, w_ptr, w_row, w_val, a, n_settle, jacobian):
    """Static-mode output ``y (n_out,)`` of one input ``x (n_in,)`` and, with
    ``jacobian``, ``dy/dx (n_out, n_in)`` (else an empty (0, 0) array), in original units.

    The recursion of :meth:`probmp.regression.esn.EchoStateNetwork.evaluate_static` for one input, with ``h``
    and ``J = dh/dx`` carried together: unit ``i`` holds ``(h_i, J_i1, ..., J_i n_in)``
    in row ``i`` of ``S``, padded to a multiple of 8 columns and stored flat (row stride
    ``s``), so that the recurrent product ``Sᵀ W`` gathers, column by column of the
    sparse ``W`` (CSC: ``w_ptr``, ``w_val``, and ``w_row`` the row indices times ``s``,
    unsigned), eight columns at a time in registers.

    ``M = [A_in; c_in; A_hᵀ]`` (n_in + 1 + n_out, N) and ``Mx = [A_x; c_out]``
    (n_in + 1, n_out) are the static-mode constants with the input and output standardisation
    folded in, computed once per fitted network in :mod:`probmp.regression.esn`.
    """
    n_in, n_out = Mx.shape[0] - 1, Mx.shape[1]
    N = M.shape[1]
    stride = row_stride(n_in)
    nb = stride // 8                         # blocks of 8 columns
    drive = M[n_in].copy()
    for k in range(n_in):
        xk = x[k]
        for i in range(N):
            drive[i] += xk * M[k, i]
    S = np.zeros(N * stride)
    for i in range(N):
        t = math.tanh(drive[i])
        S[i * stride] = a * t
        if jacobian:
            g = a * (1.0 - t * t)
            for k in range(n_in):
                S[i * stride + 1 + k] = M[k, i] * g
    P = np.empty(8)
    for _ in range(n_settle - 1):
        S_new = S.copy()
        for j in range(N):
            if not jacobian:                     # h only
                p0 = 0.0
                for p in range(w_ptr[j], w_ptr[j + 1]):
                    p0 += S[w_row[p]] * w_val[p]
                c = j * stride
                S_new[c] = (1.0 - a) * S[c] + a * math.tanh(p0 + drive[j])
                continue
            for b in range(nb):
                p0 = p1 = p2 = p3 = p4 = p5 = p6 = p7 = 0.0
                off = numba.uint64(8 * b)
                for p in range(w_ptr[j], w_ptr[j + 1]):   # column j of Sᵀ W
                    c = w_row[p] + off
                    w = w_val[p]
                    p0 += S[c] * w
                    p1 += S[c + numba.uint64(1)] * w
                    p2 += S[c + numba.uint64(2)] * w
                    p3 += S[c + numba.uint64(3)] * w
                    p4 += S[c + numba.uint64(4)] * w
                    p5 += S[c + numba.uint64(5)] * w
                    p6 += S[c + numba.uint64(6)] * w
                    p7 += S[c + numba.uint64(7)] * w
                P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7] = p0, p1, p2, p3, p4, p5, p6, p7
                c = j * stride + 8 * b
                if b == 0:
                    t = math.tanh(P[0] + drive[j])
                    S_new[c] = (1.0 - a) * S[c] + a * t
                    g = a * (1.0 - t * t)
                for k in range(1 if b == 0 else 0, 8):
                    col = 8 * b + k - 1                  # input of this column
                    if col < n_in:
                        S_new[c + k] = (1.0 - a) * S[c + k] + (M[col, j] + P[k]) * g
        S = S_new
    y = Mx[n_in].copy()
    for o in range(n_out):
        for k in range(n_in):
            y[o] += x[k] * Mx[k, o]
    JY = np.empty((n_out, n_in) if jacobian else (0, 0))
    for o in range(n_out):                       # Sᵀ A_h, eight columns at a time
        row = n_in + 1 + o
        if not jacobian:
            for i in range(N):
                y[o] += S[i * stride] * M[row, i]
            continue
        for b in range(nb):
            t0 = t1 = t2 = t3 = t4 = t5 = t6 = t7 = 0.0
            for i in range(N):
                ah = M[row, i]
                c = i * stride + 8 * b
                t0 += S[c] * ah
                t1 += S[c + 1] * ah
                t2 += S[c + 2] * ah
                t3 += S[c + 3] * ah
                t4 += S[c + 4] * ah
                t5 += S[c + 5] * ah
                t6 += S[c + 6] * ah
                t7 += S[c + 7] * ah
            P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7] = t0, t1, t2, t3, t4, t5, t6, t7
            for k in range(8):
                col = 8 * b + k - 1
                if col < 0:
                    y[o] += P[0]
                elif col < JY.shape[1]:
                    JY[o, col] = Mx[col, o] + P[k]
    return y, JY


@numba.njit(cache=True)
def static_output(x, args):
    """:func:`static_eval`'s output ``y (n_out,)`` of one input ``x (n_in,)``, without the Jacobian,
    with the constants after the input packed in one tuple ``args`` (the form a compiled caller
    takes a regressor in, e.g. :func:`ds.flight._kernels.midpoint_rollout`)."""
    return static_eval(x, *args, False)[0]
