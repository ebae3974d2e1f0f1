"""Coupled dynamical systems for reach and grasp (Shukla & Billard, RAS 2012).

A **master** DS drives the hand position x_m (relative to the target: the target is the
origin), ẋ_m = f_m(x_m); a **slave** DS drives the fingers x_s, and a **coupling** model makes
the fingers follow the hand's progress instead of the clock:

    Φ(x_m) = ‖x_m‖                         (the distance to the target),
    Ψ(Φ)   = E[x_s | Φ]                     (GMR on a GMM over (Φ, x_s)),
    ẋ_s    = α f_s(x_s* + β (x_s − Ψ(Φ(x_m)))),

with f_s the slave's learned field and x_s* its attractor (the closed hand). Master and
slave are certified SEDS models (:class:`ds.seds.SEDS`); the coupled system is a cascade: x_m
converges to 0 whatever the fingers do, then Ψ(Φ) → Ψ(0) and the slave, stable for every
fixed input, converges to it (the fingers close when, and because, the hand arrives). When
the target jumps, Φ jumps up, Ψ(Φ) goes back to the open hand and the fingers re-open before
closing again (the tests check this). The finger state here is one closure variable
(0 open … 1 closed); the hand models of :mod:`robots.hand` map it to finger joints.

The **orientation** is not a slave of this system: it is its own DS (a timed linear DS on
the rotation group, in :mod:`robots.catching`), because the hand's orientation must reach the
catch orientation at the catch time independently of the distance.

Demonstrations (the teacher, never seen by the learner)
-------------------------------------------------------
:func:`reach_grasp_demonstrations` simulates human reach-and-grasp recordings: the hand
starts 0.25–0.55 m from the target in a random direction and follows a minimum-jerk path
(duration 0.8–1.2 s) with a lateral bow (up to 25 % of the distance, vanishing at both ends);
the finger closure starts at rest (0.3), opens during the first 0.15 s, stays open while the
hand is far and closes as a function of the **distance** — c(Φ) = 1 − σ((Φ − φ_c)/w)
normalised to c(0) = 1, φ_c ~ N(0.07, 0.01) m, w ~ U(0.012, 0.02) m — as in the human data of
the paper (grasp closure tied to the distance, not the time); measurement noise 2 mm / 0.01.
"""

from __future__ import annotations

import numpy as np

from ds._cds_kernels import finger_rate  # (public here for compiled callers: robots._catching_kernels.control_step)
from ds.base import DynamicalSystem
from ds.seds import SEDS
from probmp.gmm import GaussianMixture
from probmp.io import pack, register, unpack
from probmp.validation import check_array, check_demos, check_fitted, check_int, check_positive, check_random_state

__all__ = ["CoupledDS", "reach_grasp_demonstrations"]


def reach_grasp_demonstrations(n: int, dt: float = 0.01, random_state=None):
    """Simulated human reach-and-grasp demonstrations (the teacher of the module docstring).

    Parameters
    ----------
    n : int
        Demonstrations.
    dt : float
        Sampling period [s].
    random_state : None, int or Generator

    Returns
    -------
    hand : list of ndarray (T_i, 3)
        Hand positions relative to the target (ending at the origin) [m].
    fingers : list of ndarray (T_i, 1)
        Finger closure (0 open, 1 closed).
    """
    n = check_int(n, "n", minimum=1, maximum=100_000)
    dt = check_positive(dt, "dt")
    rng = check_random_state(random_state)
    hand, fingers = [], []
    for _ in range(n):
        d0 = rng.uniform(0.25, 0.55)
        u = rng.standard_normal(3)
        u /= np.linalg.norm(u)
        side = np.cross(u, rng.standard_normal(3))
        side /= np.linalg.norm(side)
        T = rng.uniform(0.8, 1.2)
        t = np.arange(0.0, T + 1e-9, dt)
        s = t / T
        mj = 10 * s**3 - 15 * s**4 + 6 * s**5
        bow = rng.uniform(0.0, 0.25) * d0 * np.sin(np.pi * mj)
        x = (d0 * (1 - mj))[:, None] * u + bow[:, None] * side
        x[-1] = 0.0
        phi = np.linalg.norm(x, axis=1)
        pc, w = rng.normal(0.07, 0.01), rng.uniform(0.012, 0.02)
        sig = 1.0 / (1.0 + np.exp(-(phi - pc) / w))
        c = (1.0 - sig) / (1.0 - 1.0 / (1.0 + np.exp(pc / w)))
        c = np.clip(c + 0.3 * np.exp(-t / 0.05), 0.0, 1.0)
        x[:-1] += 0.002 * rng.standard_normal((len(t) - 1, 3))
        c[:-1] = np.clip(c[:-1] + 0.01 * rng.standard_normal(len(t) - 1), 0.0, 1.0)
        c[-1] = 1.0
        hand.append(x)
        fingers.append(c[:, None])
    return hand, fingers


def _velocities(paths, dt):
    return [np.gradient(p, dt, axis=0) for p in paths]


@register
class CoupledDS(DynamicalSystem):
    """The coupled hand–finger DS of the module docstring on the joint state (x_m (d_m,), x_s (d_s,)).

    Parameters
    ----------
    master : ds.seds.SEDS
        Fitted, on hand positions relative to the target (attractor at the origin).
    coupling : probmp.gmm.GaussianMixture
        Fitted over (Φ, x_s) (1 + d_s dimensions).
    slave : ds.seds.SEDS
        Fitted, on the finger state (attractor: the closed hand).
    alpha : float
        Speed scale of the slave.
    beta : float
        Gain on the slave's deviation from the coupling's desired fingers.

    Notes
    -----
    Built from fitted parts (:meth:`from_demonstrations` fits them from demonstrations); not
    an estimator itself. ``predict`` follows the DS protocol on rows (x_m, x_s).
    """

    rollout_method = "rk4"

    def __init__(self, master, coupling, slave, alpha: float = 1.0, beta: float = 1.0):
        for name, model, cls in (("master", master, SEDS), ("coupling", coupling, GaussianMixture),
                                 ("slave", slave, SEDS)):
            if not isinstance(model, cls):
                raise TypeError(f"{name} must be a fitted {cls.__name__}, got {type(model).__name__}")
        check_fitted(master, "A_")
        check_fitted(slave, "A_")
        check_fitted(coupling, "means_")
        self.master, self.coupling, self.slave = master, coupling, slave
        self.d_m = master.target_.shape[0]
        self.d_s = slave.target_.shape[0]
        if coupling.means_.shape[1] != 1 + self.d_s:
            raise ValueError(f"coupling must be a mixture over (Φ, x_s) = {1 + self.d_s} dimensions, "
                             f"got {coupling.means_.shape[1]}")
        self.alpha = check_positive(alpha, "alpha")
        self.beta = check_positive(beta, "beta")

    # ------------------------------------------------------------ fitting
    @classmethod
    def from_demonstrations(cls, hand, fingers, dt: float, n_master: int = 4, n_slave: int = 2, n_coupling: int = 5,
                            alpha: float = 1.0, beta: float = 1.0, max_iter: int = 60, random_state=None):
        """Fit master, coupling and slave from demonstrations and couple them.

        Parameters
        ----------
        hand : list of array_like (T_i, d_m)
            Hand paths relative to the target (each ends at the origin).
        fingers : list of array_like (T_i, d_s)
            Finger states, same lengths.
        dt : float
            Sampling period [s].
        n_master, n_slave, n_coupling : int
            Gaussians of the three models.
        alpha, beta : float
        max_iter : int
            SEDS refinement iterations.
        random_state : None, int or Generator

        Returns
        -------
        CoupledDS

        Notes
        -----
        Master and slave are SEDS's bare fitted fields (``SEDS(horizon=None)``): both are certified
        globally asymptotically stable by their quadratic V, and the time to reach is set by
        :class:`ds.timed.TimedReach` in the catching loop, not by SEDS's shaped 3T rate; the
        catching benchmark's numbers were measured on these fields.
        """
        hand = check_demos(hand, "hand")
        fingers = check_demos(fingers, "fingers")
        if len(hand) != len(fingers) or any(len(a) != len(b) for a, b in zip(hand, fingers)):
            raise ValueError("hand and fingers must hold demonstrations of the same lengths")
        dt = check_positive(dt, "dt")
        rng = check_random_state(random_state)
        seeds = rng.integers(0, 2**31 - 1, 3)
        master = SEDS(n_components=n_master, horizon=None, max_iter=max_iter, random_state=int(seeds[0])).fit(
            hand, _velocities(hand, dt), target=np.zeros(hand[0].shape[1]))
        closed = np.mean([f[-1] for f in fingers], axis=0)
        slave = SEDS(n_components=n_slave, horizon=None, max_iter=max_iter, random_state=int(seeds[1])).fit(
            fingers, _velocities(fingers, dt), target=closed)
        Z = np.vstack([np.column_stack([np.linalg.norm(h, axis=1), f]) for h, f in zip(hand, fingers)])
        coupling = GaussianMixture(n_components=n_coupling, reg_covar=1e-5, random_state=int(seeds[2])).fit(Z)
        return cls(master, coupling, slave, alpha=alpha, beta=beta)

    # ------------------------------------------------------------ the system
    def desired_fingers(self, phi) -> np.ndarray:
        """Ψ(Φ): the coupling's finger state at distances Φ (n,) -> (n, d_s)."""
        phi = check_array(phi, "phi", finite=True).reshape(-1, 1)
        return self.coupling.regress(phi, [0])

    def finger_velocity(self, x_m, x_s) -> np.ndarray:
        """ẋ_s = α f_s(x_s* + β (x_s − Ψ(Φ(x_m)))) for rows x_m (n, d_m), x_s (n, d_s) -> (n, d_s)."""
        x_m = np.atleast_2d(check_array(x_m, "x_m"))
        x_s = np.atleast_2d(check_array(x_s, "x_s"))
        if x_m.shape[1] != self.d_m or x_s.shape != (len(x_m), self.d_s):
            raise ValueError(f"x_m must be (n, {self.d_m}) and x_s (n, {self.d_s}), got {x_m.shape} and {x_s.shape}")
        psi = self.desired_fingers(np.linalg.norm(x_m, axis=1))
        return self.alpha * self.slave.predict(self.slave.target_ + self.beta * (x_s - psi))

    def finger_rate_function(self, phi_max: float = 1.0, n_grid: int = 401, compiled: bool = True):
        """The slave through the coupling as a scalar function for a control loop: ``rate(c, phi) -> float``.

        ẋ_s = α f_s(x_s* + β (c − Ψ̃(min(Φ, φ_max)))) for a one-dimensional slave (the closure c), with Ψ̃
        the linear interpolation of Ψ (:meth:`desired_fingers`) tabulated once at ``n_grid`` distances
        over [0, ``phi_max``] — :meth:`finger_velocity` given the distance Φ instead of the hand, on the
        tabulated coupling (the catching loop's Ψ, :mod:`robots.catching`). Neither ``c`` nor ``phi``
        is checked (floats; the loop calls it at 1 kHz).

        Parameters
        ----------
        phi_max : float
            The largest tabulated distance [m] (beyond it Ψ̃ is Ψ(φ_max)).
        n_grid : int
            Tabulated distances (2 to 10**6).
        compiled : bool
            One compiled call (:func:`ds._cds_kernels.finger_rate`; the numbers of ``np.interp`` and the
            compiled :func:`ds.timed.single_point_field` bit for bit); False: ``np.interp`` and the
            single-point field's numpy formula (the kernel's reference, the benchmarks' baseline; the
            same to rounding).

        Returns
        -------
        callable
            ``rate(c: float, phi: float) -> float``, with the attribute ``kernel_arguments``: the arguments
            of :func:`ds._cds_kernels.finger_rate` after ``(c, phi)`` (a tuple; None for ``compiled=False``),
            for a compiled caller (:func:`robots._catching_kernels.control_step`).
        """
        from ds.timed import mixture_constants, single_point_field

        if self.d_s != 1:
            raise ValueError(f"finger_rate_function needs a one-dimensional slave, this one has d_s = {self.d_s}")
        phi_max = check_positive(phi_max, "phi_max")
        n_grid = check_int(n_grid, "n_grid", minimum=2, maximum=10**6)
        if not isinstance(compiled, (bool, np.bool_)):
            raise TypeError(f"compiled must be a bool, got {compiled!r}")
        grid = np.linspace(0.0, phi_max, n_grid)
        psi = np.ascontiguousarray(self.desired_fingers(grid)[:, 0])
        c_star = self.slave.target_.astype(float).copy()
        alpha, beta = float(self.alpha), float(self.beta)
        if compiled:
            args = (phi_max, grid, psi, *mixture_constants(self.slave), c_star, alpha, beta)

            def rate(c, phi):
                return finger_rate(c, phi, *args)
        else:
            args = None
            f = single_point_field(self.slave, compiled=False)

            def rate(c, phi):
                return alpha * f(c_star + beta * (np.array([c]) - np.interp(min(phi, phi_max), grid, psi)))[0]
        rate.kernel_arguments = args
        return rate

    def predict(self, X) -> np.ndarray:
        """(ẋ_m, ẋ_s) at rows (x_m, x_s) (n, d_m + d_s)."""
        X = np.atleast_2d(check_array(X, "X"))
        if X.ndim != 2 or X.shape[1] != self.d_m + self.d_s:
            raise ValueError(f"X must have shape (n, {self.d_m + self.d_s}), got {X.shape}")
        xm, xs = X[:, :self.d_m], X[:, self.d_m:]
        return np.hstack([self.master.predict(xm), self.finger_velocity(xm, xs)])

    def attractor(self) -> np.ndarray:
        """(0, Ψ(0)): the hand at the target and the fingers at the coupling's state there."""
        return np.concatenate([self.master.target_, self.desired_fingers([0.0])[0]])

    def certificates(self) -> tuple[float, float]:
        """SEDS certificates (master, slave): both negative (:meth:`ds.seds.SEDS.certificate`)."""
        return self.master.certificate(), self.slave.certificate()

    # ------------------------------------------------------------ model files
    def to_state(self):
        params, arrays = {"alpha": self.alpha, "beta": self.beta}, {}
        for name in ("master", "coupling", "slave"):
            entry, a = pack(getattr(self, name), name)
            params[name] = entry
            arrays.update(a)
        return params, arrays

    @classmethod
    def from_state(cls, params, arrays):
        return cls(*(unpack(params[n], arrays, n) for n in ("master", "coupling", "slave")),
                   alpha=params["alpha"], beta=params["beta"])
