"""Input checks shared by every public entry point of probmp, ds and robots.

Each check raises ``ValueError`` (or ``TypeError``) naming the argument, what was
expected and what was given, and returns the validated array as float64.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["check_array", "check_demos", "check_fitted", "check_int", "check_positive", "check_spd",
           "check_random_state", "check_float", "check_output", "MAX_ELEMENTS", "MAX_STEPS"]

#: Largest number of array entries an entry point allocates from a count it is given
#: (8 GB of float64): a larger request is refused with a ``ValueError`` naming the count
#: rather than failing with ``MemoryError`` (or after hours).
MAX_ELEMENTS = 10**9

#: Largest number of time steps of a rollout, plan or prediction.
MAX_STEPS = 10**7


def _refuse_text(x, name: str) -> None:
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be numeric, got a {type(x).__name__} {x!r:.40}")


def check_array(x, name: str, ndim: int | None = None, shape: tuple | None = None,
                min_rows: int = 1, finite: bool = True, positive: bool = False) -> np.ndarray:
    """Return ``x`` as a float64 array after checking its shape and values.

    Parameters
    ----------
    x : array_like
    name : str
        Argument name used in error messages.
    ndim : int, optional
        Required number of dimensions.
    shape : tuple, optional
        Required shape; ``None`` entries match any size.
    min_rows : int
        Minimum size of the first axis (for ``ndim >= 1``).
    finite : bool
        Reject NaN and inf.
    positive : bool
        Require every entry to be > 0.
    """
    _refuse_text(x, name)
    try:
        raw = np.asarray(x)
        if raw.dtype.kind in "USVc":
            raise TypeError(f"dtype {raw.dtype}")
        if raw.dtype.kind == "O" and any(isinstance(v, (str, bytes)) for v in raw.ravel()[:1000]):
            raise TypeError("strings")
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array, got {type(x).__name__}"
                        f"{' of dtype ' + str(np.asarray(x).dtype) if isinstance(x, np.ndarray) else ''}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.ndim >= 1 and arr.shape[0] < min_rows:
        raise ValueError(f"{name} needs at least {min_rows} sample(s) along its first axis, got {arr.shape[0]}")
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got {x!r}")
    return arr


def check_demos(demos, name: str, n_dims: int | None = None, min_steps: int = 2) -> list[np.ndarray]:
    """Validate a set of demonstrations.

    Parameters
    ----------
    demos : list of array_like, each (n_steps, n_dims), or array (n_demos, n_steps, n_dims)
    name : str
    n_dims : int, optional
        Required dimension; by default that of the first demonstration.
    min_steps : int
        Minimum number of samples per demonstration.

    Returns
    -------
    list of ndarray, each (n_steps_i, n_dims)
    """
    if isinstance(demos, np.ndarray):
        if demos.ndim == 2:
            raise ValueError(f"{name} must be a list of (n_steps, n_dims) arrays or an (n_demos, n_steps, n_dims) array, got one 2-D array; wrap it in a list")
        if demos.ndim != 3:
            raise ValueError(f"{name} must be an (n_demos, n_steps, n_dims) array, got shape {demos.shape}")
        demos = list(demos)
    if not isinstance(demos, Sequence) or len(demos) == 0:
        raise ValueError(f"{name} must be a non-empty list of demonstrations")
    out = []
    for i, demo in enumerate(demos):
        arr = check_array(demo, f"{name}[{i}]", ndim=2, min_rows=min_steps)
        if n_dims is None:
            n_dims = arr.shape[1]
        if arr.shape[1] != n_dims:
            raise ValueError(f"{name}[{i}] has {arr.shape[1]} dimensions, expected {n_dims}")
        out.append(arr)
    return out


def check_int(value, name: str, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as an int, checking that it is an integer (not a bool) in range.

    Raises ``TypeError`` for a non-integer (a float such as 3.0 included) and
    ``ValueError`` for a value below ``minimum`` or above ``maximum``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return int(value)


def check_float(value, name: str, minimum: float | None = None, maximum: float | None = None) -> float:
    """Return ``value`` as a finite float, optionally within [minimum, maximum].

    Raises ``TypeError`` for a non-number (a string included) and ``ValueError`` for
    NaN, inf or a value out of range.
    """
    _refuse_text(value, name)
    if np.ndim(value) != 0:
        raise TypeError(f"{name} must be a number, got an array of shape {np.shape(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a number, got {type(value).__name__}") from exc
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value!r}")
    return v


def check_output(value, name: str, shape: tuple) -> np.ndarray:
    """Check what a user's callable ``name`` returned: a finite float array of ``shape``.

    Raises ``ValueError`` saying that the callable returned the wrong shape or
    non-finite values (and ``TypeError`` for a non-numeric result).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must return a numeric array, got {type(value).__name__}") from exc
    if arr.shape != tuple(shape):
        raise ValueError(f"{name} returned shape {arr.shape}, expected {tuple(shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} returned NaN or inf")
    return arr


def check_positive(value, name: str, strict: bool = True) -> float:
    """Return ``value`` as a float, checking that it is finite and positive."""
    _refuse_text(value, name)
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a number, got {type(value).__name__}") from exc
    if not np.isfinite(v) or v < 0 or (strict and v == 0):
        raise ValueError(f"{name} must be {'> 0' if strict else '>= 0'}, got {value!r}")
    return v


def check_spd(matrix, name: str) -> np.ndarray:
    """Check that ``matrix`` (..., d, d) is symmetric positive definite; return it."""
    m = check_array(matrix, name)
    if m.ndim < 2 or m.shape[-1] != m.shape[-2]:
        raise ValueError(f"{name} must be square (..., d, d), got shape {m.shape}")
    scale = max(1.0, float(np.max(np.abs(m))) if m.size else 1.0)
    if not np.allclose(m, np.swapaxes(m, -1, -2), atol=1e-10 * scale, rtol=0):
        raise ValueError(f"{name} must be symmetric")
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"{name} must be positive definite") from exc
    return m


def check_random_state(random_state) -> np.random.Generator:
    """Turn ``None``, an int or a Generator into a ``numpy.random.Generator``."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None:
        return np.random.default_rng()
    if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, (bool, np.bool_)):
        if random_state < 0:
            raise ValueError(f"random_state must be None, a non-negative int or a numpy Generator, got {random_state}")
        return np.random.default_rng(random_state)
    raise TypeError(f"random_state must be None, an int or a numpy Generator, got {type(random_state).__name__}")


def check_fitted(model, attribute: str) -> None:
    """Raise :class:`sklearn.exceptions.NotFittedError` unless ``model`` has ``attribute``.

    Parameters
    ----------
    model : object
        The estimator.
    attribute : str
        A fitted attribute (its name ends in ``_``) that ``fit`` sets.
    """
    from sklearn.exceptions import NotFittedError

    if getattr(model, attribute, None) is None:
        raise NotFittedError(f"this {type(model).__name__} is not fitted yet: call fit first")
