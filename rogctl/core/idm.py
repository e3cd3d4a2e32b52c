"""PDM-Lite's IDM target speed, compiled (:func:`~rogctl.core.expert.pdm_lite.idm_target_speed` reads
the expert's configuration and calls :func:`idm_speeds`).

``s* = s0 + v·T + v·(v − v_lead) / (2√(a·b))``, ``dv/dt = a·(1 − (v/v_des)^δ − (s*/s)²)`` with the gap
``s = max(min_gap, gap + t·v_lead − x)`` closing as the ego advances ``x``, integrated with classical
RK4, one step per frame. ``tests/test_experts.py`` holds the same integration on Python floats and checks
that the two agree bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def stopping_speed(gap_m, v_lead, s0_m: float, decel_mps2: float):
    """The highest speed [m/s] from which braking at ``decel_mps2`` sheds the speed difference to a leader
    driving ``v_lead`` before the gap closes to ``s0_m``: v_lead + √(2·b·(gap − s0)) — for a red light
    (v_lead = 0), the speed that still stops s0 short of it (PDMLiteConfig.idm_stop_decel_mps2).
    Arrays or floats (:func:`idm_speeds` calls it per leader)."""
    return np.maximum(v_lead, 0.0) + np.sqrt(2.0 * decel_mps2 * np.maximum(gap_m - s0_m, 0.0))


@njit(cache=True, error_model="numpy")
def idm_speeds(gap_m, v_lead, v, v_desired, s0_m, headway_s, a, sqrt_ab, min_gap, exponent, steps, h, cap):
    """IDM's target speed [m/s] ``(K,)`` towards leaders at ``gap_m (K,)`` [m] driving ``v_lead (K,)``
    [m/s], from the ego speed ``v`` and the desired ``v_desired`` [m/s]: ``steps`` RK4 steps of ``h``
    [s] of ``dv/dt`` (:func:`idm_accel`; ``sqrt_ab`` = 2√(a·b)), then capped at :func:`stopping_speed`
    for ``cap`` > 0 [m/s²]. ``exponent`` (δ) comes as a float: to an integer power numba multiplies,
    which rounds differently from ``pow``."""
    out = np.empty(len(gap_m))
    for k in range(len(gap_m)):
        gap, lead = gap_m[k], v_lead[k]
        t, x, vel = 0.0, 0.0, v
        # Classical RK4 with the speed held at ≥ 0 in every stage: at a gap near 0.1 m IDM asks for
        # ~10⁴ m/s², and an unclamped explicit stage overshoots to a large negative speed whose
        # (v/v_des)^4 term then flips the result positive.
        for _ in range(steps):
            k1x, k1v = vel, idm_accel(t, x, vel, gap, lead, v_desired, s0_m, headway_s, a, sqrt_ab, min_gap, exponent)
            k2x = max(vel + h / 2 * k1v, 0.0)
            k2v = idm_accel(t + h / 2, x + h / 2 * k1x, k2x, gap, lead, v_desired, s0_m, headway_s, a, sqrt_ab, min_gap, exponent)
            k3x = max(vel + h / 2 * k2v, 0.0)
            k3v = idm_accel(t + h / 2, x + h / 2 * k2x, k3x, gap, lead, v_desired, s0_m, headway_s, a, sqrt_ab, min_gap, exponent)
            k4x = max(vel + h * k3v, 0.0)
            k4v = idm_accel(t + h, x + h * k3x, k4x, gap, lead, v_desired, s0_m, headway_s, a, sqrt_ab, min_gap, exponent)
            x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            vel = max(vel + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v), 0.0)
            t += h
        out[k] = min(vel, stopping_speed(gap, lead, s0_m, cap)) if cap > 0.0 else vel
    return out


@njit(cache=True, error_model="numpy")
def idm_accel(t, x, vel, gap, lead, v_desired, s0_m, headway_s, a, sqrt_ab, min_gap, exponent):
    """IDM's acceleration [m/s²] at time t of the integration, the ego ``x`` [m] on at speed ``vel``."""
    ratio = (s0_m + vel * headway_s + vel * (vel - lead) / sqrt_ab) / max(gap + t * lead - x, min_gap)
    return a * (1.0 - (vel / v_desired) ** exponent - ratio * ratio)
