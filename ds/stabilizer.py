"""The online stabilizing command of the report (Sec. 1.1.2, Eqs. 3-7).

Given any estimate f(ξ) of a first-order dynamical system ξ̇ = f(ξ) (a GMR or LWPR
model, or an arbitrary callable) and a target ξ*, the stabilized system is

    ξ̇ = F(ξ) = f(ξ) + u(ξ, f(ξ))                                          (Eq. 3)

with, for ξ ≠ ξ*,

    ξ̄ = (ξ − ξ*) / ‖ξ − ξ*‖                                               (Eq. 4)
    α = ξ̄ᵀ f(ξ)                                                           (Eq. 5)
    u = −φ(α) (α + ρ) ξ̄                                                   (Eq. 6)
    ρ = κ_ξ exp(−σ_ξ ‖ξ − ξ*‖) + κ_ξ̇ (1 − exp(−σ_ξ̇ ‖ξ̇‖)) exp(−σ_ξ̇ ‖f(ξ)‖)

and the activation φ of Eq. 7 in the corrected, continuous form (ARCHITECTURE.md,
"Corrections to the report")::

    φ(α) = 1                     for α > 0
    φ(α) = ½ (1 + cos(τ α))      for −π/τ ≤ α ≤ 0
    φ(α) = 0                     for α < −π/τ

Notes on the reading of Eq. 6 taken here
----------------------------------------
* ξ̄ is the unit vector from the target to ξ (Eq. 4, the sign corrected in
  ARCHITECTURE.md): it points *away* from the target, so α > 0 means that f moves away
  from ξ* and α is the radial speed of f.
* Eq. 7 as printed is discontinuous; the code uses the continuous activation above, which
  rises from 0 at α = −π/τ to 1 at α = 0 (ARCHITECTURE.md).
* The report writes exp(−σ_ξ ‖ξ‖); the library measures ξ relative to the target,
  exp(−σ_ξ ‖ξ − ξ*‖), so the result does not depend on the choice of origin.
* ξ̇ in the second term of ρ is the current velocity of the system. A first-order DS
  has no velocity state besides the one it commands; by default ξ̇ is taken as f(ξ)
  (the velocity the system would have without the command). A measured velocity (a
  robot's) can be passed instead through ``xi_dot``.

Any Lyapunov function (the generalisation of issue 22)
-----------------------------------------------------
Eqs. 4-7 are the case V = ½‖ξ − ξ*‖² of a command that works for any continuously
differentiable V that is positive definite and radially unbounded about ξ* and whose
gradient vanishes only at ξ* (e.g. the learned WSAQF of :mod:`ds.clf`): replace the unit
vector ξ̄ of Eq. 4 by the unit gradient

    ḡ = ∇V(ξ) / ‖∇V(ξ)‖,   α = ḡᵀ f(ξ),   u = −φ(α) (α + ρ) ḡ,

so that V̇ = ∇V(ξ)ᵀ F = ‖∇V(ξ)‖ (α − φ(α)(α + ρ)) < 0 by the argument below (with
‖ξ − ξ*‖ replaced by ‖∇V‖). For V = ½‖ξ − ξ*‖², ∇V = ξ − ξ* and ḡ = ξ̄: the command is
Eqs. 4-7, computed by the same operations (bit for bit the same numbers). The command is
the minimal one in the direction it acts: it is zero wherever f already decreases V with
the margin (α < −π/τ), it only removes (part of) the component of f along ḡ, and it is
continuous wherever ∇V is (away from ξ*). Pass V as ``lyapunov`` (an object with a
``gradient(X)`` method, (n, d) -> (n, d)) to :class:`Stabilized`, or its gradient at the
points as ``gradient`` to :func:`stabilizing_command`; ρ keeps measuring the distance
‖ξ − ξ*‖.

A rate in the demonstrations' time scale. The margin ρ of Eq. 6 is a speed that decays
with the distance, so far from the target the report's command guarantees only a slow
decrease. The optional rate term λ ≥ 0 (``rate``, 1/time; 0 is the report's command)
applies the command to α' = α + λ‖ξ − ξ*‖ instead of α:

    u = −φ(α') (α' + ρ) ḡ,   V̇ = ‖∇V‖ (α'(1 − φ(α')) − φ(α')ρ − λ‖ξ − ξ*‖) ≤ −λ‖∇V‖‖ξ − ξ*‖,

and u = 0 where f already decreases V with the margin π/τ + λ‖ξ − ξ*‖. For
V = ½‖ξ − ξ*‖² the distance then decays at least as e^{−λt}.

An exponential rate of V itself. The decay term ρ ≥ 0 (``decay``, 1/time, with V's values
passed as ``value``; V = ½‖ξ − ξ*‖² by default) shifts α by the speed along ḡ that a decay
of V at the rate ρ needs, α' = α + λ‖ξ − ξ*‖ + ρV/‖∇V‖, so that

    V̇ = ‖∇V‖ (α'(1 − φ(α')) − φ(α')ρ_κ) − λ‖∇V‖‖ξ − ξ*‖ − ρV ≤ −ρV,

V(ξ(t)) ≤ V(ξ(0)) e^{−ρt} along every path, with no bound on ∇V needed. ρ may vary from
point to point (one value per row); :class:`ds.clf.CLFDS` makes it a function of V to
state its rate in the demonstrations' time units.

Stability. With V = ½‖ξ − ξ*‖², V̇ = (ξ − ξ*)ᵀF = ‖ξ − ξ*‖ (α − φ(α)(α + ρ)).
For α > 0 this is −‖ξ − ξ*‖ρ; in the band −π/τ ≤ α ≤ 0 it is
‖ξ − ξ*‖(α(1 − φ) − φρ), a sum of two non-positive terms that never vanish together;
for α < −π/τ it is ‖ξ − ξ*‖α. Since ρ ≥ κ_ξ exp(−σ_ξ‖ξ − ξ*‖) > 0, V̇ < 0 for every
ξ ≠ ξ*. Near the target the radial speed tends to −κ_ξ (wherever α > −π/τ), so F is
discontinuous at ξ* itself: trajectories reach ξ* in finite time, and F(ξ*) is defined
as 0 (u(ξ*) = −f(ξ*)) so that the target is an equilibrium. A fixed-step integrator
therefore ends within about κ_ξ·dt of the target. Where α < −π/τ the command is
exactly zero and f is left untouched.

:class:`Stabilized` follows the dynamical-system protocol of :mod:`ds.base` (explicit
Euler by default); :func:`stabilizing_command` is the command itself, shared with
:class:`ds.incremental.IncrementalDS`.
"""

from __future__ import annotations

import numpy as np

from ds.base import DynamicalSystem
from ds.scaled import row_norms, unit_rows
from probmp.validation import check_array, check_positive

__all__ = ["activation", "stabilizing_command", "Stabilized", "as_field", "evaluate_field",
           "check_stabilizer_params", "check_points", "check_lyapunov", "decay_command", "direction_form_field"]


def activation(alpha, tau):
    """Activation φ(α) of Eq. 7, in the corrected continuous form.

    Parameters
    ----------
    alpha : float or array_like, any shape
        Radial component α = ξ̄ᵀf of the velocity (Eq. 5).
    tau : float
        Slope parameter τ > 0; φ rises from 0 to 1 over −π/τ ≤ α ≤ 0.

    Returns
    -------
    phi : float or ndarray, same shape as ``alpha``
        Values in [0, 1]; continuous and non-decreasing in α.
    """
    tau = check_positive(tau, "tau")
    phi = _phi(check_array(alpha, "alpha"), tau)
    return float(phi) if phi.ndim == 0 else phi


def _phi(a, tau):
    """φ on a validated array (the body of :func:`activation`)."""
    phi = np.where(a > 0.0, 1.0, 0.5 * (1.0 + np.cos(tau * np.clip(a, -np.pi / tau, 0.0))))
    return np.where(a < -np.pi / tau, 0.0, phi)


def as_field(f, name="f"):
    """Turn a callable or a fitted model with ``.predict`` into a vector field.

    Parameters
    ----------
    f : callable or object with ``predict``
        Maps an (n, d) array of positions to an (n, d) array of velocities.
    name : str
        Argument name used in error messages.

    Returns
    -------
    field : callable
        ``field(X)`` with X (n, d) returning (n, d).
    """
    if hasattr(f, "predict") and callable(f.predict):
        return f.predict
    if callable(f):
        return f
    raise TypeError(f"{name} must be a callable or a fitted model with .predict, got {type(f).__name__}")


def evaluate_field(f, X, name="f"):
    """Evaluate a user's field on validated rows and check what it returned.

    Parameters
    ----------
    f : callable
        The field (e.g. from :func:`as_field`).
    X : ndarray (n, d)
        Validated positions.
    name : str
        Name of the callable in error messages.

    Returns
    -------
    ndarray (n, d)
        ``f(X)`` as floats.

    Raises
    ------
    ValueError
        If ``f(X)`` does not have the shape (n, d) (one point's (d,) is accepted for n = 1)
        or holds NaN or inf; the message says what ``f`` returned.
    TypeError
        If ``f(X)`` is not numeric.
    """
    out = f(X)
    try:
        fX = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must return a numeric array of shape {X.shape}, got {type(out).__name__}") from exc
    if fX.shape != X.shape:
        if X.shape[0] == 1 and fX.shape == X.shape[1:]:
            fX = fX[None]
        else:
            raise ValueError(f"{name} must return an array of shape {X.shape} (one velocity per row of X), "
                             f"got shape {fX.shape}")
    if not np.isfinite(fX).all():
        raise ValueError(f"{name} returned non-finite values (NaN or inf) at {int(np.sum(~np.isfinite(fX).all(axis=1)))} "
                         f"of {X.shape[0]} points")
    return fX


def check_stabilizer_params(kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau):
    """Validate the parameters of the stabilizing command.

    Returns
    -------
    dict
        ``kappa_xi`` > 0, ``kappa_xidot`` >= 0, ``sigma_xi``, ``sigma_xidot``, ``tau`` > 0 as floats.

    Raises
    ------
    ValueError
        Naming the parameter.
    """
    return {"kappa_xi": check_positive(kappa_xi, "kappa_xi"),
            "kappa_xidot": check_positive(kappa_xidot, "kappa_xidot", strict=False),
            "sigma_xi": check_positive(sigma_xi, "sigma_xi"),
            "sigma_xidot": check_positive(sigma_xidot, "sigma_xidot"),
            "tau": check_positive(tau, "tau")}


def check_lyapunov(lyapunov, name="lyapunov"):
    """The gradient of a Lyapunov function as a callable, or None for V = ½‖ξ − ξ*‖².

    Parameters
    ----------
    lyapunov : None or object with a callable ``gradient``
        E.g. a fitted :class:`ds.clf.WSAQF`; ``gradient(X)`` maps (n, d) points to (n, d).
    name : str
        Argument name used in error messages.

    Returns
    -------
    None or callable

    Raises
    ------
    TypeError
        Naming ``name``, if the object has no callable ``gradient``.
    """
    if lyapunov is None:
        return None
    grad = getattr(lyapunov, "gradient", None)
    if not callable(grad):
        raise TypeError(f"{name} must be None or an object with a gradient(X) method (e.g. a fitted "
                        f"ds.clf.WSAQF), got {type(lyapunov).__name__}")
    return grad


def check_points(X, n_dims, name="X"):
    """X as an (n, n_dims) float array (one point (n_dims,) becomes (1, n_dims)).

    Raises
    ------
    ValueError
        Naming ``name``, for a wrong shape or NaN/inf.
    """
    X = check_array(X, name)
    if X.ndim == 1:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != n_dims:
        raise ValueError(f"{name} must have shape (n, {n_dims}), got {X.shape}")
    return X


def stabilizing_command(X, fX, target, kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau, xi_dot=None,
                        gradient=None, rate=0.0, value=None, decay=0.0):
    """Stabilizing command u(ξ, f(ξ)) of Eq. 6, for V = ½‖ξ − ξ*‖² or any V.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        Positions ξ.
    fX : array_like, shape (n, d)
        Values f(ξ).
    target : ndarray, shape (d,)
        ξ*.
    kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau : float
        Validated parameters (:func:`check_stabilizer_params`).
    xi_dot : array_like, shape (n, d), optional
        Current velocity of the system for the κ_ξ̇ term; defaults to ``fX``.
    gradient : array_like, shape (n, d), optional
        ∇V at the rows of X for a general Lyapunov function V (module docstring); by default
        ξ − ξ*, the gradient of V = ½‖ξ − ξ*‖² (Eqs. 4-7). A zero row (other than at the
        target) leaves f unchanged there.
    rate : float or array_like (n,)
        λ ≥ 0 (1/time, or one per row), the rate term of the module docstring: the command acts on
        α' = α + λ‖ξ − ξ*‖ instead of α, so V̇ ≤ −λ‖∇V‖‖ξ − ξ*‖. 0 (the default) is the
        report's command.
    value : array_like, shape (n,), optional
        V at the rows of X, for ``decay``; by default ½‖ξ − ξ*‖² (with ``gradient`` given,
        ``value`` must be given too when ``decay`` > 0).
    decay : float or array_like (n,)
        ρ ≥ 0 (1/time, or one per row, e.g. a function of V): the command also shifts α by
        ρV/‖∇V‖, so V̇ ≤ −ρV (module docstring).

    Returns
    -------
    u : ndarray, shape (n, d)
        −f(ξ*) at the target, so that F(ξ*) = 0.
    alpha : ndarray, shape (n,)
        α of Eq. 5 (0 at the target): the component of f along the unit gradient of V.
    """
    X = check_array(X, "X", ndim=2)
    target = check_array(target, "target", shape=(X.shape[1],))
    fX = check_array(fX, "fX", shape=X.shape)
    xi_dot = fX if xi_dot is None else check_array(xi_dot, "xi_dot", shape=X.shape)
    gradient = None if gradient is None else check_array(gradient, "gradient", shape=X.shape)
    rate = check_positive(rate, "rate", strict=False) if np.ndim(rate) == 0 else \
        check_array(rate, "rate", shape=(X.shape[0],))
    if np.ndim(rate) and np.any(rate < 0):
        raise ValueError("rate must be >= 0 at every row")
    decay = check_positive(decay, "decay", strict=False) if np.ndim(decay) == 0 else \
        check_array(decay, "decay", shape=(X.shape[0],))
    if np.ndim(decay) and np.any(decay < 0):
        raise ValueError("decay must be >= 0 at every row")
    if value is not None:
        value = check_array(value, "value", shape=(X.shape[0],))
    elif np.any(decay > 0) and gradient is not None:
        raise ValueError("value (V at the rows of X) is required with decay > 0 and a gradient")
    return _command_core(X, fX, target, kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau, xi_dot, gradient, rate,
                         value, decay)


def _command_core(X, fX, target, kappa_xi, kappa_xidot, sigma_xi, sigma_xidot, tau, xi_dot=None, gradient=None,
                 rate=0.0, value=None, decay=0.0):
    """:func:`stabilizing_command` on arrays that are already validated (no checks).

    The fast path of a caller that validated its inputs once (a rollout, a 1 kHz loop);
    same arguments and results as :func:`stabilizing_command` (``rate`` may be an (n,)
    array: a rate that varies continuously with ξ keeps V̇ ≤ −λ(ξ)‖∇V‖‖ξ − ξ*‖).
    """
    if xi_dot is None:
        xi_dot = fX
    # the geometry in normalised form (ds.scaled): the unit vector and the distances never
    # square an unscaled coordinate, so the command survives coordinates near 1e±300
    diff = X - target
    if gradient is None:
        xbar, r = unit_rows(diff)
        gnorm = r
    else:
        xbar, gnorm = unit_rows(gradient)
        r = row_norms(diff)
    at_target = ~np.any(diff != 0.0, axis=1)
    alpha = np.einsum("ij,ij->i", xbar, fX)
    alpha[at_target] = 0.0
    speed_f = row_norms(fX)
    speed = speed_f if xi_dot is fX else row_norms(xi_dot)
    rho = (kappa_xi * np.exp(-sigma_xi * r)
           + kappa_xidot * (1.0 - np.exp(-sigma_xidot * speed)) * np.exp(-sigma_xidot * speed_f))
    excess = alpha + rate * r if np.ndim(rate) or rate > 0 else alpha
    if np.ndim(decay) or decay > 0:
        V = 0.5 * r * r if value is None else value
        excess = excess + decay * V / np.where(gnorm > 0.0, gnorm, 1.0)
    phi = _phi(excess, tau)
    u = -(phi * (excess + rho))[:, None] * xbar
    u[at_target] = -fX[at_target]
    return u, alpha


def decay_command(fX, diff, value, gradient, decay, kappa_xi, sigma_xi, tau, distance=None):
    """The command with a decay term for any V, on validated rows, in plain numpy.

    The one-point query path of :class:`ds.clf.CLFDS` and :class:`ds.seds.SEDS`
    (``horizon_method="command"``): :func:`stabilizing_command` with κ_ξ̇ = 0, ``gradient``,
    ``value`` and ``decay`` given, computed with ordinary norms (the scaled norms of
    :mod:`ds.scaled`, which survive coordinates near 1e±300, cost more than the GMR of a
    single point); the same numbers to rounding (tests).

    Parameters
    ----------
    fX : ndarray (n, d)
        f(ξ).
    diff : ndarray (n, d)
        ξ − ξ*.
    value : ndarray (n,)
        V(ξ).
    gradient : ndarray (n, d)
        ∇V(ξ).
    decay : ndarray (n,) or float
        ρ ≥ 0 (1/time): V̇ ≤ −ρV where the command acts.
    kappa_xi, sigma_xi, tau : float
        As in :func:`stabilizing_command`.
    distance : ndarray (n,), optional
        ‖ξ − ξ*‖ per row, for a caller that passes ``diff``, ``value`` and ``gradient`` on each
        row's direction (scaled, so that points within 1e-300 of the target, where ‖ξ − ξ*‖²
        underflows, keep their command); by default ‖diff‖.

    Returns
    -------
    u : ndarray (n, d)
        −f(ξ*) at the target (distance 0), so that F(ξ*) = 0.

    Raises
    ------
    ValueError
        If ``decay`` is negative or NaN somewhere (the only check: the arrays are the caller's).
    """
    if not np.all(decay >= 0.0):
        raise ValueError("decay must be >= 0 at every row (a rate, 1/time)")
    r = np.sqrt(np.einsum("ij,ij->i", diff, diff)) if distance is None else distance
    gn = np.sqrt(np.einsum("ij,ij->i", gradient, gradient))
    gn = np.where(gn > 0.0, gn, 1.0)
    gh = gradient / gn[:, None]
    excess = np.einsum("ij,ij->i", gh, fX) + decay * value / gn
    u = -(_phi(excess, tau) * (excess + kappa_xi * np.exp(-sigma_xi * r)))[:, None] * gh
    at_target = r == 0.0
    if at_target.any():
        u[at_target] = -fX[at_target]
    return u


def direction_form_field(f, diff, value_gradient, rate, kappa_xi, sigma_xi, tau, bare):
    """F = f + u with :func:`decay_command` evaluated on each row's direction, for a V with
    V(s x̃) = s² Ṽ_s(x̃) (a quadratic V, the WSAQF with P_l scaled by s).

    On x̃ = (ξ − ξ*)/s, s = max|ξ − ξ*|, V = s²Ṽ, ∇V = s∇̃ and V/‖∇V‖ = sṼ/‖∇̃‖, so points within
    1e-300 of the target, where ‖ξ − ξ*‖² and V underflow, keep their command instead of zero.

    Parameters
    ----------
    f : ndarray (n, d)
        f(ξ).
    diff : ndarray (n, d)
        ξ − ξ*.
    value_gradient : callable
        (x̃ (n, d), s (n,)) -> (Ṽ (n,), ∇̃ (n, d)).
    rate : callable
        V (n,) -> ρ(V) (n,), the certified decay rate.
    kappa_xi, sigma_xi, tau : float
        As in :func:`decay_command`.
    bare : str
        The method that gives the unstabilized field, named in the error.

    Returns
    -------
    ndarray (n, d)

    Raises
    ------
    ValueError
        Where ``rate`` gives a negative or NaN rate, or F leaves the float range (V grows at
        least as ‖ξ − ξ*‖², the rate as a power of V).
    """
    s = np.max(np.abs(diff), axis=1)
    s = np.where(s > 0.0, s, 1.0)
    xt = diff / s[:, None]
    vt, gt = value_gradient(xt, s)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        rho = rate(vt * s * s)
    if not np.all(rho >= 0.0):
        raise ValueError("rate must give a rate >= 0 (1/time) at every row")
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        u = decay_command(f, xt, vt * s, gt, rho, kappa_xi, sigma_xi, tau,
                          distance=s * np.sqrt(np.einsum("ij,ij->i", xt, xt)))
        out = f + u
    if not np.isfinite(out).all():
        raise ValueError("X lies so far from the target that the certified decay's velocity exceeds the float "
                         "range (V grows at least as ‖ξ − ξ*‖² and the rate ρ(V) as V^far_exponent); "
                         f"{bare}(X) gives the unstabilized field there")
    return out


class Stabilized(DynamicalSystem):
    """A dynamical system made globally asymptotically stable at ``target``.

    ``Stabilized(f, target).predict(X)`` returns ξ̇ = f(ξ) + u(ξ, f(ξ)) (Eqs. 3-7) for
    each row of X; see the module docstring for the equations and the stability argument.
    The constructor only stores its arguments (scikit-learn's rule); they are validated
    where they are used (``predict``, ``command``, ``rollout``), with errors naming them.

    Parameters
    ----------
    f : callable or fitted model with ``predict``
        The unstabilized field, (n, d) -> (n, d).
    target : array_like, shape (d,)
        The attractor ξ*.
    kappa_xi : float
        κ_ξ > 0, gain of the term that pulls towards the target (velocity units).
    kappa_xidot : float
        κ_ξ̇ ≥ 0, gain of the velocity-dependent term (velocity units).
    sigma_xi : float
        σ_ξ > 0, decay of the first term with the distance to the target (1/length).
    sigma_xidot : float
        σ_ξ̇ > 0, decay of the second term with the speed (1/velocity).
    tau : float
        τ > 0, slope of the activation; the stability margin band is α ∈ [−π/τ, 0].
    lyapunov : None or object with ``gradient(X)``
        The Lyapunov function V the command makes decrease (e.g. a fitted
        :class:`ds.clf.WSAQF` with its minimum at ``target``); None: V = ½‖ξ − ξ*‖², the
        report's Eqs. 4-7 (module docstring, "Any Lyapunov function").
    """

    rollout_method = "euler"

    def __init__(self, f, target, kappa_xi=0.1, kappa_xidot=0.1, sigma_xi=1.0,
                 sigma_xidot=1.0, tau=10.0, lyapunov=None):
        self.f = f
        self.target = target
        self.kappa_xi = kappa_xi
        self.kappa_xidot = kappa_xidot
        self.sigma_xi = sigma_xi
        self.sigma_xidot = sigma_xidot
        self.tau = tau
        self.lyapunov = lyapunov

    def attractor(self) -> np.ndarray:
        """The target ξ*, shape (d,)."""
        return check_array(self.target, "target", ndim=1)

    @property
    def n_dims(self):
        """d, the dimension of ``target``."""
        return self.attractor().shape[0]

    def command(self, X, fX, xi_dot=None):
        """Stabilizing command u(ξ, f(ξ)) of Eq. 6.

        Parameters
        ----------
        X : array_like, shape (n, d)
            Positions ξ.
        fX : array_like, shape (n, d)
            Values f(ξ).
        xi_dot : array_like, shape (n, d), optional
            Current velocity of the system for the κ_ξ̇ term; defaults to ``fX``.

        Returns
        -------
        u : ndarray, shape (n, d)
        alpha : ndarray, shape (n,)
            α of Eq. 5 (0 at the target).
        """
        target = self.attractor()
        X = check_points(X, target.shape[0])
        grad = check_lyapunov(self.lyapunov)
        return stabilizing_command(X, fX, target, **self._params(), xi_dot=xi_dot,
                                   gradient=None if grad is None else grad(X))

    def _params(self):
        return check_stabilizer_params(self.kappa_xi, self.kappa_xidot, self.sigma_xi, self.sigma_xidot,
                                       self.tau)

    def predict(self, X, xi_dot=None):
        """Stabilized velocity F(ξ) = f(ξ) + u(ξ, f(ξ)).

        Parameters
        ----------
        X : array_like, shape (n, d) or (d,)
        xi_dot : array_like, shape (n, d), optional
            Measured velocity for the κ_ξ̇ term (default: f(ξ)).

        Returns
        -------
        F : ndarray, shape (n, d)
        """
        field = self._field(xi_dot)
        return field(check_points(X, self.attractor().shape[0]))

    __call__ = predict

    def _field(self, xi_dot=None):
        """F on validated (n, d) rows, the parameters validated once (the rollout's field)."""
        f = as_field(self.f)
        target = self.attractor()
        params = self._params()
        grad = check_lyapunov(self.lyapunov)

        def field(X):
            fX = evaluate_field(f, X, "f")
            u, _ = stabilizing_command(X, fX, target, **params, xi_dot=xi_dot,
                                       gradient=None if grad is None else grad(X))
            return fX + u

        return field

    def lyapunov_derivative(self, X):
        """V̇ = ∇V(ξ)ᵀ F(ξ), shape (n,); ∇V = ξ − ξ* for the default V = ½‖ξ − ξ*‖²."""
        target = self.attractor()
        X = check_points(X, target.shape[0])
        grad = check_lyapunov(self.lyapunov)
        g = X - target if grad is None else np.asarray(grad(X), dtype=float)
        return np.einsum("ij,ij->i", g, self.predict(X))
