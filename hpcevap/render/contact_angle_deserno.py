"""Dynamic contact angles at rigid walls (paper §7, Eqs. 20, 22-24) from Deserno's meniscus.

Deserno (2004) solved the meniscus at a vertical wall in arc-length form: with l the capillary length and
psi0 the angle between the far (horizontal) liquid surface and the surface at the wall,

    x(s, psi0) = l [u cosh u + (u cos(psi0/2) - (1 - cos psi0)) sinh u] / (cosh u + cos(psi0/2) sinh u)
    y(s, psi0) = 2 l sin(psi0/2) / (cosh u + cos(psi0/2) sinh u),                u = s / l,      (Eq. 20)

x along the unperturbed surface away from the wall, y the rise along the wall. In the paper's correction
(Eq. 21) the wall is the rigid, Deserno's "horizontal" surface is the extruded footprint (perpendicular to
the rigid, a 90 degree contact angle), x is the distance from the rigid and y widens the footprint. The
paper takes s ~ x; here x(s) = distance is inverted by Newton's method (dx/ds = cos psi(s), psi(s) =
4 atan(tan(psi0/4) exp(-s/l)), Deserno's closed form), so the surface meets the wall at exactly psi0 from
the normal: the contact angle alpha = pi/2 - psi0 (Eq. 24) is realised, not pi/2 - atan(sin psi0).

Eq. 22: alpha_rec(v) = pi/2 - A_rec |v|^(1/3), alpha_adv(v) = pi/2 + A_adv |v|^(1/3) (capillary number ~
alpha^3, Kister 1993); Eq. 23 blends them with the static alpha_base by p, the cosine between the wall
offset of the evaluation point and the velocity. Every function has a NumPy twin for the tests.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

__all__ = [
    "advancing_angle",
    "dynamic_contact_angle",
    "meniscus_offset",
    "meniscus_x",
    "meniscus_y",
    "receding_angle",
]

NEWTON_ITERATIONS = 6
"""x(s) is smooth, monotone and x'' ~ sin(psi)^2 / l small: 6 steps reach float32 round-off from s = x."""


@wp.func
def meniscus_x(s: float, psi0: float, l: float) -> float:
    """Eq. 20, x(s, psi0): distance from the wall of the meniscus point at arc length s [m]."""
    u = s / l
    c = wp.cos(0.5 * psi0)
    ch = wp.cosh(u)
    sh = wp.sinh(u)
    return l * (u * ch + (u * c - (1.0 - wp.cos(psi0))) * sh) / (ch + c * sh)


@wp.func
def meniscus_y(s: float, psi0: float, l: float) -> float:
    """Eq. 20, y(s, psi0): rise of the meniscus along the wall at arc length s [m]."""
    u = s / l
    return 2.0 * l * wp.sin(0.5 * psi0) / (wp.cosh(u) + wp.cos(0.5 * psi0) * wp.sinh(u))


@wp.func
def meniscus_offset(distance: float, psi0: float, l: float) -> float:
    """d of Eq. 24: Deserno's y at the arc length whose x is ``distance`` from the wall [m]."""
    if psi0 == 0.0:
        return 0.0
    s = wp.max(distance, 0.0)
    t0 = wp.tan(0.25 * psi0)
    for _ in range(NEWTON_ITERATIONS):
        # beyond ~40 l the meniscus is flat to float32: cosh/sinh would overflow for nothing
        if s > 40.0 * l:
            return 0.0
        psi = 4.0 * wp.atan(t0 * wp.exp(-s / l))
        s = wp.max(s - (meniscus_x(s, psi0, l) - distance) / wp.max(wp.cos(psi), 0.05), 0.0)
    if s > 40.0 * l:
        return 0.0
    return meniscus_y(s, psi0, l)


@wp.func
def receding_angle(speed: float, a_rec: float) -> float:
    """Eq. 22, alpha_rec(v) [rad], kept in [0, pi/2]."""
    return wp.clamp(0.5 * wp.pi - a_rec * wp.pow(speed, 1.0 / 3.0), 0.0, 0.5 * wp.pi)


@wp.func
def advancing_angle(speed: float, a_adv: float) -> float:
    """Eq. 22, alpha_adv(v) [rad], kept in [pi/2, pi]."""
    return wp.clamp(0.5 * wp.pi + a_adv * wp.pow(speed, 1.0 / 3.0), 0.5 * wp.pi, wp.pi)


@wp.func
def dynamic_contact_angle(p: float, alpha_base: float, alpha_rec: float, alpha_adv: float) -> float:
    """Eq. 23: p^4 blends towards alpha_rec behind (narrow tail), p^(1/4) towards alpha_adv in front."""
    if p < 0.0:
        q = p * p * p * p
        return q * alpha_rec + (1.0 - q) * alpha_base
    q = wp.pow(wp.min(p, 1.0), 0.25)
    return q * alpha_adv + (1.0 - q) * alpha_base


# -- NumPy twins (tests, host-side checks) ---------------------------------------------------------------
def meniscus_x_np(s: np.ndarray | float, psi0: float, l: float) -> np.ndarray:
    u = np.asarray(s, np.float64) / l
    c = math.cos(0.5 * psi0)
    ch, sh = np.cosh(u), np.sinh(u)
    return l * (u * ch + (u * c - (1.0 - math.cos(psi0))) * sh) / (ch + c * sh)


def meniscus_y_np(s: np.ndarray | float, psi0: float, l: float) -> np.ndarray:
    u = np.asarray(s, np.float64) / l
    return 2.0 * l * math.sin(0.5 * psi0) / (np.cosh(u) + math.cos(0.5 * psi0) * np.sinh(u))


def receding_angle_np(speed: float, a_rec: float) -> float:
    return float(np.clip(0.5 * math.pi - a_rec * speed ** (1.0 / 3.0), 0.0, 0.5 * math.pi))


def advancing_angle_np(speed: float, a_adv: float) -> float:
    return float(np.clip(0.5 * math.pi + a_adv * speed ** (1.0 / 3.0), 0.5 * math.pi, math.pi))


def dynamic_contact_angle_np(p: float, alpha_base: float, alpha_rec: float, alpha_adv: float) -> float:
    if p < 0.0:
        return p**4 * alpha_rec + (1.0 - p**4) * alpha_base
    q = min(p, 1.0) ** 0.25
    return q * alpha_adv + (1.0 - q) * alpha_base
