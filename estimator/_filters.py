"""Private filters of the offline identification (IDIM-LS data preparation).

Two filters, in the order of Gautier's inverse-dynamics identification:

1. the *position filter*, a zero-phase Butterworth low-pass on the recorded positions
   (``scipy.signal.sosfiltfilt``), followed by central differences for the velocity
   and acceleration;
2. the *parallel filter*, a linear-phase FIR low-pass applied to the force and to
   every column of the regressor alike, evaluated only at the decimated output
   samples (polyphase, ``scipy.signal.upfirdn``).

Because the FIR has a finite support and the Butterworth's impulse response decays
geometrically, a long record can be processed in overlapping pieces with the same
result as in one piece: :func:`settle_length` gives the overlap after which the
Butterworth's memory of a piece's edge has fallen below round-off.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, firwin, sosfiltfilt, upfirdn

from ._types import FloatArray

# Samples per period of the position cutoff that central differences need: their
# gain error sin(w dt) / (w dt) is 6.5 % at 1/10 of the sampling rate.
SAMPLES_PER_PERIOD = 10.0
# FIR half length per unit of decimation (numtaps = 2 * 10 * D + 1, as the FIR
# variant of scipy.signal.decimate).
_TAPS_PER_DECIMATION = 10


def require_sampling(dt: float, cutoff: float, name: str = "t") -> None:
    """Refuse a sampling period too coarse for a position cutoff [Hz].

    Examples
    --------
    >>> require_sampling(0.001, 100.0)
    >>> try:
    ...     require_sampling(0.04, 10.0)
    ... except ValueError as exc:
    ...     print(str(exc)[:61])
    t: sampling period 0.04 s is too coarse for a position cutoff
    """
    limit = 1.0 / (SAMPLES_PER_PERIOD * cutoff)
    if dt > limit * (1.0 + 1e-9):
        msg = (
            f"{name}: sampling period {dt:.6g} s is too coarse for a position cutoff of "
            f"{cutoff:.6g} Hz: it needs dt <= {limit:.6g} s "
            f"({SAMPLES_PER_PERIOD:.0f} samples per period of the cutoff)"
        )
        raise ValueError(msg)


def position_sos(cutoff: float, order: int, dt: float) -> FloatArray:
    """Second-order sections of the Butterworth position low-pass."""
    return np.asarray(butter(order, cutoff, btype="low", fs=1.0 / dt, output="sos"))


def settle_length(sos: FloatArray, tolerance: float) -> int:
    """Samples after which the filter's slowest mode has decayed below `tolerance`.

    For the default 4th-order Butterworth at 1/10 of the sampling rate the slowest
    pole has radius 0.795: 32 samples for 1e-3, 162 for 1e-16 (the decay length
    rounded up, plus one).

    Examples
    --------
    >>> sos = position_sos(100.0, 4, 0.001)
    >>> settle_length(sos, 1e-3), settle_length(sos, 1e-16)
    (32, 162)
    """
    radius = max(float(np.max(np.abs(np.roots(section[3:])))) for section in sos)
    return int(math.ceil(math.log(tolerance) / math.log(radius))) + 1


def parallel_taps(decimation: int, parallel_cutoff: float) -> FloatArray:
    """Linear-phase FIR taps (Hamming window) of the parallel filter.

    Length 2 c + 1 with c = 10 * decimation; cutoff `parallel_cutoff` times the
    Nyquist rate of the decimated signal.
    """
    half = _TAPS_PER_DECIMATION * decimation
    return np.asarray(firwin(2 * half + 1, parallel_cutoff / decimation, window="hamming"))


def fir_half_length(decimation: int) -> int:
    """c, the half length of the parallel FIR [samples]."""
    return _TAPS_PER_DECIMATION * decimation


def derivatives(q: FloatArray, sos: FloatArray, dt: float) -> tuple[FloatArray, ...]:
    """Filtered position, velocity and acceleration, each shaped like `q` (n, n_dof).

    q_f = filtfilt(q); dq = central difference of q_f; ddq = central difference of dq
    (the 5-point stencil (q_{k+2} - 2 q_k + q_{k-2}) / (4 dt^2)). The first and last
    two samples use one-sided differences and are never used for estimation.
    """
    q_f = sosfiltfilt(sos, q, axis=0)
    dq = np.gradient(q_f, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    return q_f, dq, ddq


def moving_outputs(dq: FloatArray, v_rest: float, decimation: int, n_out: int,
                   fraction: float) -> np.ndarray:
    """Outputs of each axis whose FIR window holds at most `fraction` samples slower
    than `v_rest`, shape (n_out, n_dof), bool.

    `dq` (velocity [m/s or rad/s], shape (n, n_dof)) spans the FIR's inputs as in
    :func:`fir_at_outputs`. At rest friction is set-valued (any force up to the
    breakaway level holds the axis), so no function of the state predicts the force
    there; a reversal at speed passes the slow band in milliseconds and stays.
    ``v_rest <= 0``: every output moves.
    """
    if v_rest <= 0:
        return np.ones((n_out, dq.shape[1]), dtype=bool)
    half = fir_half_length(decimation)
    box = np.full(2 * half + 1, 1.0 / (2 * half + 1))
    near = fir_at_outputs((np.abs(dq) < v_rest).astype(np.float64), box, decimation, n_out)
    return near <= fraction


def fir_at_outputs(x: FloatArray, taps: FloatArray, decimation: int, n_out: int) -> FloatArray:
    """Zero-phase FIR output at every `decimation`-th sample, shape (n_out, ...).

    `x` holds the input from c samples before the first output to c samples after
    the last (c = fir_half_length(decimation)); output j is
    sum_i taps[i] x[c + j D + c - i], the filter centred on input sample c + j D.
    """
    half = (len(taps) - 1) // 2
    full = upfirdn(taps, x, up=1, down=decimation, axis=0)
    first = 2 * half // decimation
    return full[first : first + n_out]
