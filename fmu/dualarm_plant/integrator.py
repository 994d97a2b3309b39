"""Fixed-step classical Runge-Kutta (RK4) for ``zddot = a(z, zdot)`` with inputs held, on Python floats.

For the first-order system ``x = [z, v]``, ``xdot = [v, a(z, v)]`` the classical
RK4 stages are ``k_j = [v_j, a_j]`` with

- ``z_2 = z + h/2 v``,   ``v_2 = v + h/2 a_1``,   ``a_2 = a(z_2, v_2)``
- ``z_3 = z + h/2 v_2``, ``v_3 = v + h/2 a_2``,   ``a_3 = a(z_3, v_3)``
- ``z_4 = z + h v_3``,   ``v_4 = v + h a_3``,     ``a_4 = a(z_4, v_4)``
- ``z+ = z + h/6 (v + 2 v_2 + 2 v_3 + v_4)``, ``v+ = v + h/6 (a_1 + 2 a_2 + 2 a_3 + a_4)``

written out for three coordinates (the closed chain's), where float arithmetic is
several times faster than numpy calls on 3-vectors.
"""

from __future__ import annotations

from typing import Callable

Vector3 = tuple[float, float, float]
Acceleration = Callable[[float, float, float, float, float, float], Vector3]


def rk4_step(acceleration: Acceleration, z: Vector3, v: Vector3, h: float, a1: Vector3) -> tuple[Vector3, Vector3]:
    """One RK4 step of size h for ``zddot = acceleration(*z, *v)``; returns the new ``(z, v)``.

    Parameters
    ----------
    acceleration : callable
        ``acceleration(z0, z1, z2, v0, v1, v2) -> (a0, a1, a2)``.
    z, v : 3 floats each  position and velocity at the start of the step
    h : float, s
    a1 : 3 floats  ``acceleration(*z, *v)``, which the caller has from the previous step
    """
    z0, z1, z2 = z
    v0, v1, v2 = v
    p0, p1, p2 = a1
    hh = 0.5 * h
    s0, s1, s2 = v0 + hh * p0, v1 + hh * p1, v2 + hh * p2                 # v_2
    q0, q1, q2 = acceleration(z0 + hh * v0, z1 + hh * v1, z2 + hh * v2, s0, s1, s2)
    u0, u1, u2 = v0 + hh * q0, v1 + hh * q1, v2 + hh * q2                 # v_3
    r0, r1, r2 = acceleration(z0 + hh * s0, z1 + hh * s1, z2 + hh * s2, u0, u1, u2)
    w0, w1, w2 = v0 + h * r0, v1 + h * r1, v2 + h * r2                    # v_4
    t0, t1, t2 = acceleration(z0 + h * u0, z1 + h * u1, z2 + h * u2, w0, w1, w2)
    h6 = h / 6.0
    return ((z0 + h6 * (v0 + 2.0 * (s0 + u0) + w0), z1 + h6 * (v1 + 2.0 * (s1 + u1) + w1),
             z2 + h6 * (v2 + 2.0 * (s2 + u2) + w2)),
            (v0 + h6 * (p0 + 2.0 * (q0 + r0) + t0), v1 + h6 * (p1 + 2.0 * (q1 + r1) + t1),
             v2 + h6 * (p2 + 2.0 * (q2 + r2) + t2)))


def rk4_state_step(derivative: Callable[[tuple], tuple], x: tuple, h: float, k1: tuple) -> tuple:
    """One classical RK4 step of size h for ``xdot = derivative(x)`` on a tuple of floats; returns the new x.

    ``k1`` is ``derivative(x)``, which the caller has from the previous step. The stages are those of
    :func:`rk4_step` for a state of any size (the point-contact plant's ``[z, dz, q]``).
    """
    hh = 0.5 * h
    k2 = derivative(tuple(xi + hh * ki for xi, ki in zip(x, k1)))
    k3 = derivative(tuple(xi + hh * ki for xi, ki in zip(x, k2)))
    k4 = derivative(tuple(xi + h * ki for xi, ki in zip(x, k3)))
    h6 = h / 6.0
    return tuple(xi + h6 * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
