"""Prediction errors of flight models from EKF-filtered states (the flight study's protocol)."""

from __future__ import annotations

import time

import numpy as np

from ds.flight.features import STATE_DIM
from ds.flight.tracker import FlightTracker
from ds.metrics import flight_errors
from probmp.validation import check_array, check_int, check_positive

__all__ = ["evaluate_predictions"]


def evaluate_predictions(models, tracker_model, throws, measurements, horizons=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8),
                         dt: float = 0.025, first_frame: int = 12, frame_stride: int = 4, tracker_options=None):
    """Prediction errors of several models from EKF-filtered states.

    Every test throw is tracked once by a :class:`FlightTracker` running
    ``tracker_model``; from the filtered state at frames ``first_frame``,
    ``first_frame + frame_stride``, ... every model predicts ``max(horizons)`` ahead
    and is compared with the ground truth.

    Parameters
    ----------
    models : dict of str -> FlightDynamics
    tracker_model : FlightDynamics
    throws : list of robots.throws.Throw
        Ground truth (sampled at the sensor rate).
    measurements : list of robots.throws.Measurements
    horizons : sequence of float
        s; multiples of ``dt``.
    dt : float
        Integration step; a multiple of the frame period.
    first_frame, frame_stride : int
    tracker_options : dict, optional
        Keyword arguments of :class:`FlightTracker`.

    Returns
    -------
    dict with
        ``position`` : {model: ndarray (n_predictions, n_horizons)} errors, m;
        ``orientation`` : {model: ndarray (n_predictions, n_horizons)} errors, rad;
        ``tracker_step_s`` : ndarray of the tracker's per-frame CPU times, s;
        ``predictions`` : {model: ndarray (n_predictions, n_steps + 1, 13)};
        ``starts`` : list of (throw index, frame index).
    """
    if len(throws) != len(measurements) or len(throws) == 0:
        raise ValueError("throws and measurements must be non-empty lists of the same length")
    horizons = check_array(horizons, "horizons", ndim=1, positive=True)
    dt = check_positive(dt, "dt")
    first_frame = check_int(first_frame, "first_frame", minimum=0)
    frame_stride = check_int(frame_stride, "frame_stride", minimum=1)
    horizon = float(horizons.max())
    frame_dt = float(measurements[0].t[1] - measurements[0].t[0])
    stride = int(round(dt / frame_dt))
    if stride < 1 or abs(stride * frame_dt - dt) > 1e-9:
        raise ValueError(f"dt ({dt}) must be a multiple of the frame period ({frame_dt})")
    cols = [int(round(h / dt)) for h in horizons]
    if any(abs(c * dt - h) > 1e-9 for c, h in zip(cols, horizons)):
        raise ValueError("horizons must be multiples of dt")
    n_ahead = int(round(horizon / frame_dt))
    n_steps = int(np.ceil(horizon / dt - 1e-9))
    starts, states, truths, step_s = [], [], [], []
    for j, (th, meas) in enumerate(zip(throws, measurements)):
        tracker = FlightTracker(tracker_model, **(tracker_options or {}))
        est = np.full((len(meas.t), STATE_DIM), np.nan)
        frames, times = meas.z, meas.t  # (Measurements.z is assembled on access: once, outside the timing)
        for k in range(len(times)):
            t0 = time.process_time()
            tracker.update(frames[k], times[k])
            step_s.append(time.process_time() - t0)
            if tracker.initialized:
                est[k] = tracker.ekf.x_
        for i in range(first_frame, len(meas.t) - n_ahead, frame_stride):
            if np.all(np.isfinite(est[i])):
                starts.append((j, i))
                states.append(est[i])
                truths.append(th.state[i:i + n_ahead + 1:stride])
    if not states:
        raise ValueError("no start frame leaves the full horizon inside the throws")
    states = np.array(states)
    truths = np.array(truths)
    out = {"position": {}, "orientation": {}, "predictions": {}, "starts": starts, "tracker_step_s": np.array(step_s)}
    for name, model in models.items():
        pred = model.rollout(states, dt, n_steps)
        pe, oe = flight_errors(pred[:, cols], truths[:, cols])
        out["position"][name], out["orientation"][name], out["predictions"][name] = pe, oe, pred
    return out
