"""The protocol of the redundancy-resolution study (issue 18): settings, split, methods, metrics.

Imported by ``benchmarks/redundancy.py``, ``figures/fig10_redundancy.py`` and notebook 06, so
that the three run the same experiment.

1. **Teaching**: :func:`robots.redundancy.explore` over the taught boxes of the scene;
   the training set is the recording decimated by ``stride`` (the control rate is 1 kHz; every
   ``stride``-th sample is kept).
2. **Learning**: each learner of :data:`robots.redundancy.LEARNERS` fits x → q (timed).
3. **Spatial split**: test paths (lines, circles, random smooth paths) in the taught boxes and
   in the held-out boxes; a held-out path keeps at least ``min_distance`` from every teaching
   sample (checked on the recorded positions).
4. **Methods**: each learner's open-loop resolution, ``dls`` (DLS with the default posture task)
   and ``dls_explicit`` (DLS with the hand-modelled obstacle term), all run through the same
   three loops (:func:`robots.redundancy.execute`).
5. **Metrics** per path: collision-free (Drake's signed distance > 0 at every 10 ms sample), the
   smallest clearance, the open-loop error ‖x_des − fk(q_des)‖ and the closed-loop error
   ‖x_des − x‖, and the joint-space distance ‖q − q_teacher(x_des)‖ of the executed posture to
   the teacher's posture (:func:`robots.redundancy_scene.teacher_posture`), at every 10th sample.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from probmp.validation import check_int, check_positive, check_random_state
from robots.redundancy import LEARNERS, dls_reference, execute, explore, learned_reference, make_learner
from robots.redundancy_scene import Clearance, RedundancyScene, sample_paths, teacher_posture

__all__ = ["StudySettings", "PathResult", "study_settings", "training_set", "fit_learners", "split_paths",
           "run_paths", "summarize", "teach_and_learn", "METHODS"]

#: every method of the study, in the order of the tables
METHODS = LEARNERS + ("dls", "dls_explicit")


@dataclass
class StudySettings:
    """Sizes of one run of the study.

    Attributes
    ----------
    teach_seconds : float
        Simulated exploration time (all sessions).
    relearn_seconds : float
        The short teaching session after the obstacle moved.
    n_heldout, n_taught : int
        Test paths in the held-out and in the taught boxes.
    path_seconds : float
        Length of one test path [s].
    stride : int
        Decimation of the 1 kHz recording for training.
    min_distance : float
        [m] of every held-out path from every teaching sample.
    """

    teach_seconds: float = 180.0
    relearn_seconds: float = 60.0
    n_heldout: int = 30
    n_taught: int = 15
    path_seconds: float = 3.0
    stride: int = 20
    min_distance: float = 0.05

    def __post_init__(self):
        for name in ("teach_seconds", "relearn_seconds", "path_seconds"):
            setattr(self, name, check_positive(getattr(self, name), name))
        self.n_heldout = check_int(self.n_heldout, "n_heldout", minimum=0, maximum=100_000)
        self.n_taught = check_int(self.n_taught, "n_taught", minimum=0, maximum=100_000)
        self.stride = check_int(self.stride, "stride", minimum=1, maximum=10_000)
        self.min_distance = check_positive(self.min_distance, "min_distance", strict=False)


def study_settings(quick: bool) -> StudySettings:
    """The full settings, or the small ones of CI (``quick``).

    Parameters
    ----------
    quick : bool

    Returns
    -------
    StudySettings
    """
    if not isinstance(quick, (bool, np.bool_)):
        raise TypeError(f"quick must be a bool, got {quick!r}")
    if quick:
        return StudySettings(teach_seconds=9.0, relearn_seconds=6.0, n_heldout=2, n_taught=1, path_seconds=1.5,
                             stride=10, min_distance=0.05)
    return StudySettings()


def training_set(exploration, stride: int):
    """The decimated recording (x, q) of an exploration: X (n, 3), Q (n, n_q).

    Parameters
    ----------
    exploration : robots.redundancy.Exploration
    stride : int

    Returns
    -------
    X, Q : ndarray
    """
    stride = check_int(stride, "stride", minimum=1, maximum=10_000)
    return exploration.x[::stride], exploration.q[::stride]


def fit_learners(X, Q, names=LEARNERS, random_state=0):
    """Fit each named learner on (X, Q); returns {name: model} and {name: fit seconds}.

    Parameters
    ----------
    X : ndarray (n, 3)
    Q : ndarray (n, n_q)
    names : sequence of str
    random_state : int

    Returns
    -------
    models, seconds : dict
    """
    models, seconds = {}, {}
    for name in names:
        model = make_learner(name, random_state=random_state)
        start = time.perf_counter()
        models[name] = model.fit(X, Q)
        seconds[name] = time.perf_counter() - start
    return models, seconds


def split_paths(scene: RedundancyScene, exploration, settings: StudySettings, random_state=None):
    """Test paths of the spatial split: {"taught": [...], "heldout": [...]} of (kind, P (k, 3)), and t (k,).

    Held-out paths keep ``settings.min_distance`` from every recorded teaching position.

    Parameters
    ----------
    scene : RedundancyScene
    exploration : robots.redundancy.Exploration
    settings : StudySettings
    random_state : None, int or Generator

    Returns
    -------
    t : ndarray (k,)
    paths : dict
    """
    if not isinstance(scene, RedundancyScene):
        raise TypeError(f"scene must be a RedundancyScene, got {type(scene).__name__}")
    if not isinstance(settings, StudySettings):
        raise TypeError(f"settings must be a StudySettings, got {type(settings).__name__}")
    rng = check_random_state(random_state)
    avoid = exploration.x_true[::10]
    out = {"taught": [], "heldout": []}
    t = None
    for region, boxes, n, kw in (("taught", scene.taught, settings.n_taught, {}),
                                 ("heldout", scene.heldout, settings.n_heldout,
                                  {"avoid": avoid, "min_distance": settings.min_distance})):
        for j, box in enumerate(boxes):
            k = n // len(boxes) + (1 if j < n % len(boxes) else 0)
            if k == 0:
                continue
            t, paths = sample_paths(box, k, duration=settings.path_seconds, dt=0.01, random_state=rng, **kw)
            out[region] += paths
    return t, out


@dataclass
class PathResult:
    """Metrics of one method on one test path.

    Attributes
    ----------
    method, region, kind : str
    clearance : ndarray (k,)
        Signed distance robot–obstacle [m] at the path's samples.
    err_open, err_closed : ndarray (k,)
        [m]
    joint_distance : ndarray (k // 10,)
        ‖q − q_teacher‖ [rad] at every 10th sample.
    execution : robots.redundancy.Execution
    """

    method: str
    region: str
    kind: str
    clearance: np.ndarray
    err_open: np.ndarray
    err_closed: np.ndarray
    joint_distance: np.ndarray
    execution: object

    @property
    def collision_free(self) -> bool:
        """Whether the robot kept a positive clearance at every sample."""
        return bool(np.all(self.clearance > 0))


def run_paths(robot, scene: RedundancyScene, models: dict, t, paths: dict, methods=METHODS, clearance=None,
              log=None):
    """Execute every method on every path; returns a list of :class:`PathResult`.

    Parameters
    ----------
    robot : robots.plant.Robot
    scene : RedundancyScene
    models : dict
        Fitted learners by name (the learned methods).
    t : ndarray (k,)
    paths : dict
        As :func:`split_paths`.
    methods : sequence of str
        Names in :data:`METHODS` (learners need an entry in ``models``).
    clearance : Clearance, optional
        Built for ``scene`` if None.
    log : callable, optional
        Called with a line of progress per path.

    Returns
    -------
    list of PathResult
    """
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"methods must be names in {METHODS}, got {m!r}")
        if m in LEARNERS and m not in models:
            raise ValueError(f"models has no fitted {m!r}")
    clearance = Clearance(robot, scene) if clearance is None else clearance
    results = []
    for region, items in paths.items():
        for kind, P in items:
            Q_teacher, _ = teacher_posture(robot, scene, P[::10])
            for m in methods:
                if m in LEARNERS:
                    Qd = learned_reference(robot, models[m], P)
                else:
                    Qd = dls_reference(robot, t, P, scene=scene if m == "dls_explicit" else None)
                ex = execute(robot, t, P, Qd)
                res = PathResult(m, region, kind, clearance.clearance(ex.q), ex.err_open, ex.err_closed,
                                 np.linalg.norm(ex.q[::10] - Q_teacher[: len(ex.q[::10])], axis=1), ex)
                results.append(res)
                if log is not None:
                    log(f"{region:8s} {kind:7s} {m:13s} clearance {res.clearance.min() * 1e3:7.1f} mm  open "
                        f"{np.median(res.err_open) * 1e3:6.2f} mm  closed {np.median(res.err_closed) * 1e3:6.3f} mm")
    return results


def summarize(results, methods=None) -> dict:
    """Per-method metrics over the paths (the benchmark's JSON keys).

    For each method: ``collision_free_heldout`` and ``collision_free_taught`` (fractions of
    paths), ``clearance_min_mm_heldout``, ``err_closed_mm_median`` and ``err_closed_mm_max``
    (all samples of all paths), ``err_open_mm_median_heldout`` and ``err_open_mm_max_heldout``,
    ``err_open_mm_median_taught``, ``joint_distance_median_heldout`` [rad], and the path counts.

    Parameters
    ----------
    results : list of PathResult
    methods : sequence of str, optional

    Returns
    -------
    dict
    """
    if not isinstance(results, (list, tuple)) or not all(isinstance(r, PathResult) for r in results):
        raise TypeError("results must be a list of PathResult (run_paths)")
    methods = list(dict.fromkeys(r.method for r in results)) if methods is None else list(methods)
    out = {}
    for m in methods:
        rs = [r for r in results if r.method == m]
        held = [r for r in rs if r.region == "heldout"]
        taught = [r for r in rs if r.region == "taught"]

        def frac(items):
            return float(np.mean([r.collision_free for r in items])) if items else None

        def cat(items, attr):
            return np.concatenate([getattr(r, attr) for r in items]) if items else np.array([np.nan])

        closed = cat(rs, "err_closed")
        out[m] = {
            "collision_free_heldout": frac(held), "collision_free_taught": frac(taught),
            "n_heldout": len(held), "n_taught": len(taught),
            "clearance_min_mm_heldout": float(np.min(cat(held, "clearance")) * 1e3),
            "clearance_min_mm_taught": float(np.min(cat(taught, "clearance")) * 1e3),
            "err_closed_mm_median": float(np.median(closed) * 1e3), "err_closed_mm_max": float(np.max(closed) * 1e3),
            "err_closed_mm_median_heldout": float(np.median(cat(held, "err_closed")) * 1e3),
            "err_open_mm_median_heldout": float(np.median(cat(held, "err_open")) * 1e3),
            "err_open_mm_max_heldout": float(np.max(cat(held, "err_open")) * 1e3),
            "err_open_mm_median_taught": float(np.median(cat(taught, "err_open")) * 1e3),
            "joint_distance_median_heldout": float(np.median(cat(held, "joint_distance"))),
        }
    return out


def teach_and_learn(robot, scene: RedundancyScene, teach_seconds: float, stride: int, names=LEARNERS,
                    random_state=0):
    """Explore for ``teach_seconds``, decimate, fit every learner: (exploration, models, fit seconds).

    Parameters
    ----------
    robot : robots.plant.Robot
    scene : RedundancyScene
    teach_seconds : float
    stride : int
    names : sequence of str
    random_state : int

    Returns
    -------
    exploration : robots.redundancy.Exploration
    models, seconds : dict
    """
    check_positive(teach_seconds, "teach_seconds")
    exploration = explore(robot, scene, duration=teach_seconds, random_state=random_state)
    X, Q = training_set(exploration, stride)
    models, seconds = fit_learners(X, Q, names, random_state=random_state)
    return exploration, models, seconds
