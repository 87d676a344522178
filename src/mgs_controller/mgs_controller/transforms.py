"""Clarke and Park transforms (amplitude-invariant), vectorised over numpy arrays.

The paper's d-q model (Eqs. 2-4) is written in the amplitude-invariant form:
the d-q current vector has the length of a phase-current amplitude and the
instantaneous power is p = 3/2 (u_d i_d + u_q i_q) (Krause, *Analysis of
Electric Machinery*, 3rd ed., Sec. 3.3; the "2/3" Clarke convention).

Conventions
-----------
- Clarke (a, b, c) -> (alpha, beta): alpha = (2/3)(a - (b + c)/2),
  beta = (b - c)/sqrt(3).  The zero-sequence part (a + b + c)/3 is dropped;
  a star winding without neutral has none (i_a + i_b + i_c = 0).
- Park (alpha, beta, theta_e) -> (d, q): d = alpha cos(theta) + beta sin(theta),
  q = -alpha sin(theta) + beta cos(theta); the d axis is aligned with the rotor
  magnet flux at electrical angle theta_e [rad] (Eq. 1 -> Eq. 2 in the paper,
  "inverse Park and Clarke" of Section 2.1).

All functions accept floats or numpy arrays (broadcast elementwise) and
return floats/arrays of the same broadcast shape.  Units are those of the
inputs (A or V); angles in rad.
"""
from __future__ import annotations

import numpy as np

#: √3, as the Clarke transform uses it (public: the drive's compiled frame uses the same constant)
SQRT3 = float(np.sqrt(3.0))

__all__ = ["SQRT3", "clarke", "inverse_clarke", "park", "inverse_park", "abc_to_dq", "dq_to_abc"]


def clarke(a, b, c):
    """Amplitude-invariant Clarke transform (a, b, c) -> (alpha, beta).

    Parameters
    ----------
    a, b, c : float or ndarray
        Phase quantities [A or V].

    Returns
    -------
    alpha, beta : float or ndarray
        Stationary-frame components [same unit]; zero sequence dropped.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.asarray(c, dtype=float)
    alpha = (2.0 / 3.0) * (a - 0.5 * (b + c))
    beta = (b - c) / SQRT3
    return alpha, beta


def inverse_clarke(alpha, beta):
    """Inverse amplitude-invariant Clarke transform (alpha, beta) -> (a, b, c).

    The result has no zero sequence: a + b + c = 0 (balanced star winding).
    """
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    a = alpha
    b = -0.5 * alpha + 0.5 * SQRT3 * beta
    c = -0.5 * alpha - 0.5 * SQRT3 * beta
    return a, b, c


def park(alpha, beta, theta_e):
    """Park rotation (alpha, beta) -> (d, q) at electrical angle theta_e [rad]."""
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    co = np.cos(theta_e)
    si = np.sin(theta_e)
    d = alpha * co + beta * si
    q = -alpha * si + beta * co
    return d, q


def inverse_park(d, q, theta_e):
    """Inverse Park rotation (d, q) -> (alpha, beta) at electrical angle theta_e [rad]."""
    d = np.asarray(d, dtype=float)
    q = np.asarray(q, dtype=float)
    co = np.cos(theta_e)
    si = np.sin(theta_e)
    alpha = d * co - q * si
    beta = d * si + q * co
    return alpha, beta


def abc_to_dq(a, b, c, theta_e):
    """Clarke then Park: phase quantities -> (d, q) at theta_e [rad]."""
    return park(*clarke(a, b, c), theta_e)


def dq_to_abc(d, q, theta_e):
    """Inverse Park then inverse Clarke: (d, q) at theta_e [rad] -> (a, b, c) (Eq. 1)."""
    return inverse_clarke(*inverse_park(d, q, theta_e))
