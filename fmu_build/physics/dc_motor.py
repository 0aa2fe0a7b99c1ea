"""Permanent-magnet DC motor, Eq. 1-2 of the paper.

Electrical part (Eq. 2):  L di/dt = v - R i - k_e w      [V]
Mechanical part (Eq. 1):  J dw/dt = k_t i - b w - tau_load [N m]

The mechanical part is assembled into the chain (the rotor is a DOF of the chain); these functions give the
electrical part and the air-gap torque for both motors (top drive and J1 motor).
"""
from __future__ import annotations

__all__ = ["di_dt", "torque", "steady_state"]


def di_dt(i, v, w, L, R, k_e):
    """Armature current derivative [A/s] for current i [A], voltage v [V], rotor speed w [rad/s]."""
    return (v - R * i - k_e * w) / L


def torque(i, k_t):
    """Air-gap torque [N m] for armature current i [A]."""
    return k_t * i


def steady_state(v, tau_load, b, R, k_t, k_e):
    """Steady speed [rad/s] and current [A] at voltage v [V] against load tau_load [N m] and viscous b [N m s/rad].

    From 0 = v - R i - k_e w and 0 = k_t i - b w - tau_load.
    """
    w = (k_t * v / R - tau_load) / (b + k_t * k_e / R)
    i = (v - k_e * w) / R
    return w, i


def step_current(i, v, w, h, L, R, k_e):
    """Armature current [A] after h [s] with v [V] and w [rad/s] held: exact solution of Eq. 2."""
    import math
    a = math.exp(-R * h / L)
    return i * a + (1.0 - a) * (v - k_e * w) / R
