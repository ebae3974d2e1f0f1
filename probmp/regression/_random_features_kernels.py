"""Compiled (numba) kernel of the random-feature hidden layer: synaptic sums and activation
fused, one row at a time in cache.

:func:`hidden_layer` computes ``H = f(gain ⊙ (U W_in + c) + bias)`` for ``f`` = ``tanh`` or
the logistic function. Its readable reference is the numpy path of
:meth:`probmp.regression.elm.ELM._hidden` with :func:`probmp.regression.plasticity.activate`
(the same formula); ``tests/test_elm.py`` checks that the two agree to a few units in the last
place on random layers and on inputs spanning the saturated ranges.

Why a kernel: numpy's ``exp`` is a scalar libm call on machines without AVX-512 (about 7 ns
an element), and the hidden layer of an ELM fit on 10⁴ × 300 is 3·10⁶ of them. Here ``exp``
is written out so that the compiler vectorises it (AVX2):

    e^v = 2^k e^r,   k = round(v / ln 2),   r = v − k ln 2  (|r| ≤ ½ ln 2, ln 2 in two parts),

``e^r`` by its Taylor polynomial to degree 13 (truncation below 2·10⁻¹⁷ on that interval), the
rounding of ``k`` by the 1.5·2⁵² trick (``k`` is the low bits of the sum) and ``2^k`` added
to the exponent bits. The argument is clamped to ±80 (``tanh`` and the logistic function are
±1 or 0/1 to double precision far before that), so ``2^k`` stays a normal number. Then
``tanh(x) = 1 − 2 / (e^{2x} + 1)`` and ``σ(x) = 1 / (1 + e^{−x})``.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["hidden_layer", "hidden_block_stats", "activate_affine"]

_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_MAGIC = 6755399441055744.0                               # 1.5 · 2⁵²
_MAGIC_BITS = int(np.array([_MAGIC]).view(np.int64)[0])


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _exp_parts(v, p, t):
    """``p[j] · 2^(bits(t[j]) − bits(1.5·2⁵²)) = e^{v[j]}`` for ``|v| ≤ 80`` (vectorised)."""
    for j in range(v.shape[0]):
        x = min(max(v[j], -80.0), 80.0)
        tj = x * _INV_LN2 + _MAGIC
        k = tj - _MAGIC
        r = (x - k * _LN2_HI) - k * _LN2_LO
        q = 1.0 / 6227020800.0
        q = q * r + 1.0 / 479001600.0
        q = q * r + 1.0 / 39916800.0
        q = q * r + 1.0 / 3628800.0
        q = q * r + 1.0 / 362880.0
        q = q * r + 1.0 / 40320.0
        q = q * r + 1.0 / 5040.0
        q = q * r + 1.0 / 720.0
        q = q * r + 1.0 / 120.0
        q = q * r + 1.0 / 24.0
        q = q * r + 1.0 / 6.0
        q = q * r + 0.5
        q = q * r + 1.0
        q = q * r + 1.0
        p[j] = q
        t[j] = tj


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _activate_scaled(v, row, t, logistic):
    """``row ← σ(x)`` for ``v = −x`` (``logistic``), else ``row ← tanh(x)`` for ``v = 2x``
    (``t``: scratch of the same length); a NaN in ``v`` gives NaN (the clamp would hide it)."""
    _exp_parts(v, row, t)
    rb = row.view(np.int64)
    tb = t.view(np.int64)
    for j in range(v.shape[0]):
        rb[j] += (tb[j] - _MAGIC_BITS) << 52
    if logistic:
        for j in range(v.shape[0]):
            row[j] = 1.0 / (1.0 + row[j])
    else:
        for j in range(v.shape[0]):
            row[j] = 1.0 - 2.0 / (row[j] + 1.0)
    for j in range(v.shape[0]):
        if v[j] != v[j]:
            row[j] = np.nan


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def hidden_layer(U, W_in, c, gain, bias, logistic, out):
    """Hidden states into ``out``.

    Parameters
    ----------
    U : ndarray (n, n_in), C-contiguous
        Standardised inputs.
    W_in : ndarray (n_in, N), C-contiguous
    c, gain, bias : ndarray (N,)
    logistic : bool
        The logistic function (else ``tanh``).
    out : ndarray (n, N), C-contiguous
        Written with ``f(gain ⊙ (U W_in + c) + bias)``; a NaN in ``U`` gives NaN in its row.
    """
    n, n_in = U.shape
    N = W_in.shape[1]
    v = np.empty(N)
    t = np.empty(N)
    scale = -1.0 if logistic else 2.0
    for i in range(n):
        row = out[i]
        for j in range(N):
            v[j] = c[j]
        for k in range(n_in):
            u = U[i, k]
            w = W_in[k]
            for j in range(N):
                v[j] += u * w[j]
        for j in range(N):
            v[j] = scale * (gain[j] * v[j] + bias[j])
        _activate_scaled(v, row, t, logistic)


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def hidden_block_stats(U, W_in, c, gain, bias, logistic, shift, Yc, out, sums, HtY_t, set_shift):
    """:func:`hidden_layer` into ``out``, then ``out -= shift`` and, for the readout's normal
    equations (:func:`probmp.regression.readout.centered_ridge_stats`), ``sums += Σ_rows out``
    and ``HtY_t += Ycᵀ out`` (n_out, N), in one more pass over the block's rows.

    Parameters
    ----------
    U, W_in, c, gain, bias, logistic
        As :func:`hidden_layer`.
    shift : ndarray (N,)
        Subtracted from every row (with ``set_shift``, first set to the block's column means:
        the first block's, so that the centring of the readout loses no precision).
    Yc : ndarray (n, n_out), C-contiguous
        The centred targets of the rows of ``U``.
    out : ndarray (n, N)
    sums : ndarray (N,), HtY_t : ndarray (n_out, N)
        Accumulated in place.
    set_shift : bool
    """
    hidden_layer(U, W_in, c, gain, bias, logistic, out)
    n, N = out.shape
    n_out = Yc.shape[1]
    if set_shift:
        shift[:] = 0.0
        for i in range(n):
            for j in range(N):
                shift[j] += out[i, j]
        for j in range(N):
            shift[j] /= n
    for i in range(n):
        row = out[i]
        for j in range(N):
            row[j] -= shift[j]
            sums[j] += row[j]
        for o in range(n_out):
            y = Yc[i, o]
            acc = HtY_t[o]
            for j in range(N):
                acc[j] += y * row[j]


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def activate_affine(S, gain, bias, logistic):
    """``S ← f(gain ⊙ S + bias)`` in place, row by row (``S`` (n, N) C-contiguous; ``gain``,
    ``bias`` (N,)): the activation of :func:`hidden_layer` for synaptic sums computed elsewhere
    (the static reservoir's settling steps). Reference:
    ``probmp.regression.plasticity.activate(gain * S + bias, activation)``."""
    n, N = S.shape
    v = np.empty(N)
    t = np.empty(N)
    scale = -1.0 if logistic else 2.0
    for i in range(n):
        row = S[i]
        for j in range(N):
            v[j] = scale * (gain[j] * row[j] + bias[j])
        _activate_scaled(v, row, t, logistic)
