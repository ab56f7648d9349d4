"""Polynomial point-to-point profiles: the paper's cubic and the quintic.

Each profile moves all joints from ``q0`` to ``qf`` (rad) in one ``duration`` (s) and is a
:class:`~arm5_pin.trajectory.piecewise.PiecewisePolynomial` of one segment, so it follows the
trajectory protocol (``duration``, vectorised ``sample(t)``, ``resample(rate_hz)``, ``to_csv``,
``metrics``, ``plot``).

========================  ==========================  =========================================
profile                   continuity                  peaks for a rest-to-rest move D in T
========================  ==========================  =========================================
:class:`CubicProfile`     C1 (acceleration jumps)     v = 1.5 D/T, a = 6 D/T^2, j = 12 D/T^3
:class:`QuinticProfile`   C2 (jerk jumps at 0, T)     v = 15/8 D/T, a = 10/sqrt(3) D/T^2, j = 60 D/T^3
========================  ==========================  =========================================

The trapezoid and the S-curve are in :mod:`.seven_segment`.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import check_duration, check_endpoints, check_optional_vector
from .piecewise import PiecewisePolynomial

#: Peak |velocity|, |acceleration|, |jerk| of the rest-to-rest cubic and quintic, as multiples
#: of D/T, D/T^2 and D/T^3.
CUBIC_PEAKS = (1.5, 6.0, 12.0)
QUINTIC_PEAKS = (15.0 / 8.0, 10.0 / math.sqrt(3.0), 60.0)


class CubicProfile(PiecewisePolynomial):
    """The paper's third-order polynomial, per joint, with given start and end velocities.

    With the constraints q(0) = q0, q(tf) = qf, qd(0) = v0, qd(tf) = vf (the paper's Eqs.
    24-27, on q(t) = a0 + a1 t + a2 t^2 + a3 t^3, Eqs. 21-23):

        a0 = q0,  a1 = v0,
        a2 = (3 (qf - q0) - (2 v0 + vf) tf) / tf^2,
        a3 = (-2 (qf - q0) + (v0 + vf) tf) / tf^3.

    With v0 = vf = 0 these are the paper's Eqs. 28-31 (a2 = 3 (qf - q0)/tf^2,
    a3 = -2 (qf - q0)/tf^3) and the motion is Eqs. 32-34:

        q(t)   = q0 + 3 (qf - q0) t^2 / tf^2 - 2 (qf - q0) t^3 / tf^3
        qd(t)  = 6 (qf - q0) t / tf^2 - 6 (qf - q0) t^2 / tf^3
        qdd(t) = 6 (qf - q0) / tf^2 - 12 (qf - q0) t / tf^3

    The acceleration starts at 6 (qf - q0)/tf^2 and ends at -6 (qf - q0)/tf^2: a motion that
    starts or ends at rest jumps by that much, which is the discontinuity the paper reports.

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        duration: tf (s), > 0.
        v0, vf: Start and end velocities (rad/s): ``None`` (0), a scalar or ``(n,)``.

    Example:
        >>> p = CubicProfile([0.0, 1.0], [1.0, 0.0], 2.0)
        >>> s = p.sample(1.0)
        >>> s.q.tolist(), s.qd.tolist()
        ([0.5, 0.5], [0.75, -0.75])
    """

    def __init__(self, q0: object, qf: object, duration: float, v0: object = None, vf: object = None) -> None:
        a, b = check_endpoints(q0, qf)
        n = a.shape[0]
        T = check_duration(duration)
        self._setup(a, b, T, check_optional_vector(v0, "v0", n), check_optional_vector(vf, "vf", n))

    @classmethod
    def _rest_to_rest(cls, a: np.ndarray, b: np.ndarray, T: float) -> CubicProfile:
        """From configurations and a duration that the caller has already checked."""
        obj = cls.__new__(cls)
        z = np.zeros_like(a)
        obj._setup(a, b, T, z, z)
        return obj

    def _setup(self, a: np.ndarray, b: np.ndarray, T: float, v_0: np.ndarray, v_f: np.ndarray) -> None:
        D = b - a
        c = np.stack([a, v_0, (3.0 * D - (2.0 * v_0 + v_f) * T) / T**2, (-2.0 * D + (v_0 + v_f) * T) / T**3], axis=1)
        PiecewisePolynomial.__init__(self, np.array([0.0, T]), c[:, None, :])
        self.q0, self.qf, self.v0, self.vf = a, b, v_0, v_f


class QuinticProfile(PiecewisePolynomial):
    """A fifth-order polynomial per joint with given start/end velocity and acceleration.

    The six constraints q, qd, qdd at t = 0 and t = T fix q(t) = sum_{i<=5} c_i t^i:

        c0 = q0, c1 = v0, c2 = a0/2,
        c3 = (20 D - (8 vf + 12 v0) T - (3 a0 - af) T^2) / (2 T^3),
        c4 = (-30 D + (14 vf + 16 v0) T + (3 a0 - 2 af) T^2) / (2 T^4),
        c5 = (12 D - 6 (vf + v0) T + (af - a0) T^2) / (2 T^5),   D = qf - q0.

    Rest to rest (all zero) this is q0 + D (10 u^3 - 15 u^4 + 6 u^5), u = t/T: the
    fifth-order polynomial the paper's conclusion calls for, with zero acceleration at both
    ends (no jump).

    Args:
        q0, qf: Start and end configurations (rad), ``(n,)``.
        duration: T (s), > 0.
        v0, vf: Start and end velocities (rad/s); a0, af: accelerations (rad/s^2); each
            ``None`` (0), a scalar or ``(n,)``.
    """

    def __init__(
        self,
        q0: object,
        qf: object,
        duration: float,
        v0: object = None,
        vf: object = None,
        a0: object = None,
        af: object = None,
    ) -> None:
        a, b = check_endpoints(q0, qf)
        n = a.shape[0]
        T = check_duration(duration)
        v_0, v_f = check_optional_vector(v0, "v0", n), check_optional_vector(vf, "vf", n)
        a_0, a_f = check_optional_vector(a0, "a0", n), check_optional_vector(af, "af", n)
        self._setup(a, b, T, v_0, v_f, a_0, a_f)

    @classmethod
    def _rest_to_rest(cls, a: np.ndarray, b: np.ndarray, T: float) -> QuinticProfile:
        """From configurations and a duration that the caller has already checked."""
        obj = cls.__new__(cls)
        z = np.zeros_like(a)
        obj._setup(a, b, T, z, z, z, z)
        return obj

    def _setup(
        self,
        a: np.ndarray,
        b: np.ndarray,
        T: float,
        v_0: np.ndarray,
        v_f: np.ndarray,
        a_0: np.ndarray,
        a_f: np.ndarray,
    ) -> None:
        D = b - a
        c = np.stack(
            [
                a,
                v_0,
                0.5 * a_0,
                (20.0 * D - (8.0 * v_f + 12.0 * v_0) * T - (3.0 * a_0 - a_f) * T**2) / (2.0 * T**3),
                (-30.0 * D + (14.0 * v_f + 16.0 * v_0) * T + (3.0 * a_0 - 2.0 * a_f) * T**2) / (2.0 * T**4),
                (12.0 * D - 6.0 * (v_f + v_0) * T + (a_f - a_0) * T**2) / (2.0 * T**5),
            ],
            axis=1,
        )
        PiecewisePolynomial.__init__(self, np.array([0.0, T]), c[:, None, :])
        self.q0, self.qf, self.v0, self.vf, self.a0, self.af = a, b, v_0, v_f, a_0, a_f
