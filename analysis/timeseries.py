"""Operations on sampled time series shared by the scenarios' analyses."""
from __future__ import annotations

import numpy as np


def moving_average(t, y, window_s: float):
    """Centred running mean of ``y`` over ``window_s`` [s] of the time axis ``t`` [s].

    Parameters
    ----------
    t : array (n,) [s], increasing (uniform or not).
    y : array (n,) or (n, k) [any unit]; finite.
    window_s : float [s]; <= 0 returns a copy of ``y``.

    Returns
    -------
    array of the shape of ``y``: the mean of the samples with |t_j - t_i| <= window_s/2
    (the edges average fewer samples).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if y.shape[:1] != t.shape:
        raise ValueError(f"y: {y.shape[0] if y.ndim else 0} samples for a time axis of {t.size}")
    if not np.all(np.isfinite(y)):
        raise ValueError("y: contains NaN or inf")
    if window_s <= 0:
        return y.copy()
    flat = y.reshape(len(t), -1)
    c = np.vstack([np.zeros((1, flat.shape[1])), np.cumsum(flat, axis=0)])
    lo = np.searchsorted(t, t - 0.5 * window_s, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s, side="right")
    return ((c[hi] - c[lo]) / np.maximum(hi - lo, 1)[:, None]).reshape(y.shape)
