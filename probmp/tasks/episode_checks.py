"""Argument checks shared by the tasks' batched rollouts (policy, episode count, start states).

Every task of :mod:`probmp.tasks` simulates many episodes at once; these functions check what
a rollout is given in one way for all of them.
"""

from __future__ import annotations

import numpy as np

from probmp.validation import MAX_ELEMENTS, MAX_STEPS, check_array, check_int, check_positive

__all__ = ["check_rollout", "check_episodes", "check_n_steps", "initial_states", "policy_output", "per_episode"]


def check_episodes(n_episodes, size: int = 1, name: str = "n_episodes") -> int:
    """``n_episodes`` as a positive int, at most what fits :data:`probmp.validation.MAX_ELEMENTS`
    when each episode holds ``size`` numbers."""
    return check_int(n_episodes, name, minimum=1, maximum=max(1, MAX_ELEMENTS // max(1, int(size))))


def check_rollout(policy, n_episodes, size: int = 1) -> int:
    """Check a rollout's ``policy`` (callable) and ``n_episodes`` (positive int, bounded as in
    :func:`check_episodes` for episodes of ``size`` numbers); return n_episodes."""
    if not callable(policy):
        raise TypeError(f"policy must be callable, got {type(policy).__name__}")
    return check_episodes(n_episodes, size)


def check_n_steps(duration: float, dt: float) -> None:
    """Refuse a ``duration / dt`` of more than :data:`probmp.validation.MAX_STEPS` steps (and a
    ``dt`` that is not > 0, a ``duration`` that is not >= 0)."""
    duration = check_positive(duration, "duration", strict=False)
    dt = check_positive(dt, "dt")
    if not duration / dt <= MAX_STEPS:
        raise ValueError(f"duration / dt must be at most {MAX_STEPS} steps, got duration={duration!r}, dt={dt!r}")


def initial_states(x0, default, n_episodes: int, n: int) -> np.ndarray:
    """Start states (n_episodes, n), a fresh array.

    Parameters
    ----------
    x0 : array_like (n,) or (n_episodes, n), or None
    default : array (n_episodes, n)
        Used when ``x0`` is None.
    n_episodes, n : int
    """
    if x0 is None:
        return np.array(default, dtype=float)
    x0 = check_array(x0, "x0")
    if x0.shape not in ((n,), (n_episodes, n)):
        raise ValueError(f"x0 must have shape ({n},) or ({n_episodes}, {n}), got {x0.shape}")
    return np.broadcast_to(x0, (n_episodes, n)).copy()


def policy_output(policy, t: int, x: np.ndarray, n_controls: int) -> np.ndarray:
    """``policy(t, x)`` as a float array, checked to be finite and (n_episodes, n_controls)
    (once per step of a batched rollout: one pass over the controls)."""
    out = policy(t, x)
    try:
        u = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"policy must return a numeric array, got {type(out).__name__} at step {t}") from exc
    if u.shape != (len(x), n_controls):
        raise ValueError(f"policy returned shape {u.shape} at step {t}, expected ({len(x)}, {n_controls})")
    if not np.isfinite(u).all():
        raise ValueError(f"policy returned NaN or inf at step {t}")
    return u


def per_episode(value, name: str, n_episodes: int) -> np.ndarray:
    """A scalar or (n_episodes,) ``value`` as a fresh (n_episodes,) float array."""
    arr = check_array(value, name)
    if arr.shape not in ((), (1,), (n_episodes,)):
        raise ValueError(f"{name} must be a scalar or have shape ({n_episodes},), got shape {arr.shape}")
    return np.broadcast_to(arr, (n_episodes,)).astype(float)
