"""Compiled (numba) kernel of the coupled DS's per-step finger rate (:mod:`ds.cds`).

Private: :mod:`ds.cds` is the public module; the kernel's readable reference is the numpy path
of :meth:`ds.cds.CoupledDS.finger_rate_function` (``compiled=False``: ``np.interp`` on the
tabulated coupling and :func:`ds.timed.single_point_field`'s numpy formula), and
tests/test_cds.py checks that they agree — bit for bit with the compiled single-point field
(the loop's numbers before this kernel), to rounding with the numpy one. The catching loop calls
it at 1 kHz, where the three numpy calls it replaces cost more than the arithmetic.
"""

import numba
import numpy as np

from ds._timed_kernels import mixture_field_one

__all__ = ["finger_rate"]


@numba.njit(cache=True)
def finger_rate(c, phi, phi_max, grid, psi, mu, Linv, log_c, A, target, c_star, alpha, beta):
    """α f_s(x_s* + β (c − Ψ̃(min(φ, φ_max)))) (float) of a one-dimensional slave: the closure ``c`` and the
    coupling distance ``phi``; Ψ̃ the linear interpolation (``np.interp``) of the tabulated ``psi`` (m,) at
    the distances ``grid`` (m,); the slave's field f_s the mixture of :func:`ds._timed_kernels.mixture_field_one`
    (``mu``, ``Linv``, ``log_c``, ``A``, its attractor ``target`` (1,)); ``c_star`` (1,) the slave's attractor
    the deviation is added to."""
    x = np.empty(1)
    x[0] = c_star[0] + beta * (c - np.interp(min(phi, phi_max), grid, psi))
    return alpha * mixture_field_one(x, mu, Linv, log_c, A, target)[0]
