"""Embedded handwriting-like demonstrations, generated in code (no data files).

The LASA dataset's licence forbids redistribution, so probmp cannot ship it. This module
generates a small stand-in that the library *may* ship: five 2-D shapes, seven
demonstrations each, in exactly the layout and units convention of
:func:`ds.datasets.load_lasa` (a :class:`ds.datasets.LasaShape` with ``source =
"embedded"``). It serves figures, notebooks and examples on a machine without the LASA
data (:func:`ds.datasets.handwriting_data` chooses); it is *not* a replacement for LASA
in benchmarks: its shapes are simpler and its variability is synthetic.

Shapes (:func:`embedded_names`):

- ``"Arc"``: a C-like arc from the top, round the left, into the target;
- ``"Hook"``: a J-like stroke down the right and curling in;
- ``"Wave"``: an S-like double bend;
- ``"Corner"``: an angle-like stroke up from the left, a rounded corner, down to the target;
- ``"Fork"`` (multi-pattern, like LASA's ``Multi_Models_*``): demonstrations 1–4 come
  along an arc from the upper left, 5–7 along a bend from the lower right, to the
  same target.

How each demonstration is generated (deterministic: the same arrays on every call and
every machine, up to floating-point round-off in the spline solve):

1. **Random numbers**: a ``numpy.random.PCG64`` generator seeded with
   ``[SEED, shape index, demonstration index]`` (``SEED = 1212``); only its uniform
   doubles in [0, 1) (``Generator.random``) are used, whose stream NumPy keeps stable.
2. **Spatial variability**: the shape's via-points (tablet-like units, the last one the
   origin) are each moved by a uniform offset in a disc of radius
   ``JITTER * (1 - j / (m - 1))`` for via-point ``j`` of ``m`` (``JITTER = 3.5``: the
   start varies most, the end point not at all); then the whole set is rotated about
   the origin by a uniform angle in ±``ROTATION_DEG`` (6°) and scaled by a uniform
   factor in [0.92, 1.08].
3. **Path**: a cubic spline with natural end conditions through the perturbed
   via-points (chord-length parameter, :class:`scipy.interpolate.CubicSpline`),
   evaluated on 4000 points and reparameterised by arc length.
4. **Timing**: the fraction ``s`` of the path's length covered at normalised time
   ``τ ∈ [0, 1]`` is the minimum-jerk profile ``s = 10 w³ − 15 w⁴ + 6 w⁵`` of a
   smooth monotone time warp ``w(τ) = τ + a sin(2πτ)/(2π) + b sin(4πτ)/(4π)`` with
   uniform ``a ∈ ±0.35``, ``b ∈ ±0.2`` (``w' > 0``): a bell-shaped speed profile,
   differently skewed in each demonstration, starting and ending at rest. The
   duration is uniform in [2.6, 4.4] s, sampled at ``N_STEPS = 1000`` points, so
   ``dt_i = T_i / 999`` (LASA: 2.5–4.7 s, 1000 points).
5. **LASA conventions**: positions are shifted so that the last one is exactly the
   origin; ``t = k dt_i``; the velocity is the forward difference
   ``vel[k] = (pos[k+1] - pos[k]) / dt_i`` with ``vel[-1] = 0``, the acceleration the
   forward difference of the velocity with ``acc[-1] = 0``; the shape's ``dt`` is the
   mean of the seven ``dt_i``.

Units follow LASA's: positions in the dataset's tablet-like units (the shapes span
about 45–65 units; LASA's about 50), velocities in units per second (peak speeds of
about 35–80; LASA's 20–60), accelerations in units per second squared.
"""

from __future__ import annotations

import functools

import numpy as np

from ds.datasets.lasa import LasaShape, names_of_kind
from probmp.validation import check_array

__all__ = ["embedded_names", "load_embedded", "generate_demonstration", "EMBEDDED_SINGLE_NAMES", "EMBEDDED_MULTI_NAMES",
           "N_DEMOS", "N_STEPS", "SEED"]

#: Seed of every demonstration's generator (with the shape and demonstration index).
SEED = 1212
#: Demonstrations per shape and samples per demonstration (as in LASA).
N_DEMOS = 7
N_STEPS = 1000
#: Radius of the uniform offset of the first via-point (it tapers to 0 at the target).
JITTER = 3.5
#: Largest rotation of a demonstration about the target, in degrees.
ROTATION_DEG = 6.0
_SCALE_RANGE = (0.92, 1.08)
_DURATION_RANGE = (2.6, 4.4)
_WARP_AMPLITUDES = (0.35, 0.2)
_N_DENSE = 4000

# Via-points of each pattern, start first, the target (the origin) last.
_ARC = ((6.0, 44.0), (-10.0, 41.0), (-21.0, 28.0), (-20.0, 12.0), (-10.0, 2.5), (0.0, 0.0))
_HOOK = ((20.0, 46.0), (19.5, 27.0), (14.0, 9.0), (6.0, 0.5), (0.0, 0.0))
_WAVE = ((34.0, 40.0), (16.0, 45.0), (0.0, 37.0), (6.0, 24.0), (22.0, 15.0), (19.0, 3.0), (0.0, 0.0))
_CORNER = ((-42.0, -3.0), (-33.0, 10.0), (-22.0, 24.0), (-14.0, 26.0), (-8.0, 15.0), (-3.0, 5.0), (0.0, 0.0))
_FORK_A = ((-30.0, 30.0), (-26.0, 16.0), (-16.0, 5.0), (-6.0, 0.5), (0.0, 0.0))
_FORK_B = ((30.0, -18.0), (22.0, -20.0), (13.0, -12.0), (6.0, -3.0), (0.0, 0.0))

# name -> one pattern per demonstration
_SHAPES = {
    "Arc": (_ARC,) * N_DEMOS,
    "Hook": (_HOOK,) * N_DEMOS,
    "Wave": (_WAVE,) * N_DEMOS,
    "Corner": (_CORNER,) * N_DEMOS,
    "Fork": (_FORK_A,) * 4 + (_FORK_B,) * 3,
}
#: The single-pattern embedded shapes.
EMBEDDED_SINGLE_NAMES = ("Arc", "Hook", "Wave", "Corner")
#: The embedded shapes whose demonstrations follow several patterns.
EMBEDDED_MULTI_NAMES = ("Fork",)


def embedded_names(kind: str = "all") -> list[str]:
    """Names of the embedded shapes.

    Parameters
    ----------
    kind : {"all", "single", "multi"}
        ``"single"``: the single-pattern shapes; ``"multi"``: those whose
        demonstrations follow several patterns (``"Fork"``); ``"all"``: both.

    Returns
    -------
    list of str
    """
    return names_of_kind(kind, EMBEDDED_SINGLE_NAMES, EMBEDDED_MULTI_NAMES)


def _arc_length_path(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense points (n_dense, 2) of the natural cubic spline through ``points`` (m, 2)
    and their cumulative arc length (n_dense,)."""
    from scipy.interpolate import CubicSpline

    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    spline = CubicSpline(chord / chord[-1], points, axis=0, bc_type="natural")
    dense = spline(np.linspace(0.0, 1.0, _N_DENSE))
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    return dense, length


def generate_demonstration(pattern, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """One demonstration of ``pattern`` (via-points (m, 2), ending at the origin).

    Parameters
    ----------
    pattern : array_like, shape (m, 2)
        Via-points, start first; the last one is the target.
    rng : numpy.random.Generator
        Source of the variability (only ``rng.random`` is called).

    Returns
    -------
    pos : ndarray, shape (N_STEPS, 2)
        Positions, ending exactly at the origin.
    dt : float
        Sampling step in seconds.
    """
    via = check_array(pattern, "pattern", ndim=2, min_rows=2).copy()
    if via.shape[1] != 2:
        raise ValueError(f"pattern must have shape (m, 2), got {via.shape}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    m = via.shape[0]
    u = rng.random((m, 2))
    radius = JITTER * np.sqrt(u[:, 0]) * (1.0 - np.arange(m) / (m - 1))   # uniform in a disc
    angle = 2.0 * np.pi * u[:, 1]
    via = via + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    rot, scale, duration, a, b = rng.random(5)
    phi = np.deg2rad(ROTATION_DEG) * (2.0 * rot - 1.0)
    scale = _SCALE_RANGE[0] + (_SCALE_RANGE[1] - _SCALE_RANGE[0]) * scale
    c, s = np.cos(phi), np.sin(phi)
    via = scale * via @ np.array([[c, s], [-s, c]])
    dense, length = _arc_length_path(via)
    tau = np.linspace(0.0, 1.0, N_STEPS)
    a = _WARP_AMPLITUDES[0] * (2.0 * a - 1.0)
    b = _WARP_AMPLITUDES[1] * (2.0 * b - 1.0)
    w = tau + a * np.sin(2.0 * np.pi * tau) / (2.0 * np.pi) + b * np.sin(4.0 * np.pi * tau) / (4.0 * np.pi)
    w[0], w[-1] = 0.0, 1.0
    progress = w ** 3 * (10.0 - 15.0 * w + 6.0 * w ** 2)                 # minimum jerk, 0 -> 1
    arc = progress * length[-1]
    pos = np.column_stack([np.interp(arc, length, dense[:, k]) for k in range(2)])
    pos -= pos[-1]
    duration = _DURATION_RANGE[0] + (_DURATION_RANGE[1] - _DURATION_RANGE[0]) * duration
    return pos, float(duration / (N_STEPS - 1))


@functools.lru_cache(maxsize=None)
def _generate(name: str) -> tuple:
    """Read-only arrays of one embedded shape (cached)."""
    index = list(_SHAPES).index(name)
    pos, vel, acc, times, dts = [], [], [], [], []
    for i, pattern in enumerate(_SHAPES[name]):
        rng = np.random.Generator(np.random.PCG64([SEED, index, i]))
        p, dt = generate_demonstration(pattern, rng)
        v = np.vstack([np.diff(p, axis=0) / dt, np.zeros((1, 2))])
        acc_i = np.vstack([np.diff(v, axis=0) / dt, np.zeros((1, 2))])
        t = np.arange(N_STEPS) * dt
        for arr in (p, v, acc_i, t):
            arr.setflags(write=False)
        pos.append(p)
        vel.append(v)
        acc.append(acc_i)
        times.append(t)
        dts.append(dt)
    target = np.zeros(2)
    target.setflags(write=False)
    return tuple(pos), tuple(vel), tuple(acc), tuple(times), float(np.mean(dts)), tuple(dts), target


def load_embedded(name: str) -> LasaShape:
    """The demonstrations of one embedded shape, in the LASA loader's layout.

    Parameters
    ----------
    name : str
        One of :func:`embedded_names` (case-sensitive, e.g. ``"Wave"``).

    Returns
    -------
    LasaShape
        ``source = "embedded"``; positions, velocities and accelerations as lists of 7
        ``(1000, 2)`` arrays in LASA-like units, times, ``dt`` (mean of ``demo_dts``)
        and ``target`` (the origin). The arrays are fresh copies.

    Raises
    ------
    ValueError
        If ``name`` is not an embedded shape.
    """
    valid = embedded_names("all")
    if not isinstance(name, str) or name not in valid:
        raise ValueError(f"name must be one of the embedded shapes {valid}, got {name!r}")
    pos, vel, acc, times, dt, dts, target = _generate(name)
    return LasaShape(
        name=name,
        positions=[p.copy() for p in pos],
        velocities=[v.copy() for v in vel],
        accelerations=[a.copy() for a in acc],
        times=[t.copy() for t in times],
        dt=dt,
        demo_dts=dts,
        target=target.copy(),
        source="embedded",
    )
