"""KCS 3-DOF MMG manoeuvring model (Yasukawa & Yoshimura 2015) as pure JAX functions.

Everything is non-dimensional (spec ``kcs_mmg.md``): lengths in L, speeds in U_des, time in
L/U_des, forces in 0.5·rho·L·d·U_des², moments in 0.5·rho·L²·d·U_des².

State ``s = [u, v, r, x, y, psi, delta]`` (shape ``(..., 7)``): surge, sway, yaw rate (body frame),
earth-frame position, heading, actual rudder angle (rad). Input: commanded rudder ``delta_c`` (rad),
clipped to ±35°. Wind: speed ``V_w`` (in U_des) and the direction it blows towards (rad, from the
earth x-axis).

Integration (:func:`step`): the rate-limited first-order rudder lag has a closed-form solution over a
step with ``delta_c`` held, so ``delta(t)`` is evaluated exactly at every RK4 stage and only the six
rigid-body states are integrated numerically. This removes the kink in ``delta_dot`` that a plain RK4
over all seven states has to step across.

The elementwise core (:func:`derivatives_soa`, :func:`step_soa`) works on the state components as
separate arrays of any common shape (structure of arrays), which is what XLA vectorises best over
thousands of ships; :func:`derivatives` and :func:`step` are the ``(..., 7)`` array API around it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

STATE_DIM = 7
STATE_NAMES = ("u", "v", "r", "x", "y", "psi", "delta")
DT = 0.3
"""One environment step (non-dimensional time; 5.6 s full scale)."""
DEFAULT_SUBSTEPS = 2
"""RK4 sub-steps per 0.3 step at the default accuracy (see tests/test_dynamics_accuracy.py)."""
MAX_RUDDER = math.radians(35.0)

# Operating envelope accepted at the Python boundary (issue: no NaN/Inf anywhere inside it).
ENVELOPE = {
    "u": (0.05, 1.5),
    "v": (-0.5, 0.5),
    "r": (-1.5, 1.5),
    "delta": (-MAX_RUDDER, MAX_RUDDER),
    "wind_speed": (0.0, 10.0),
}


@struct.dataclass
class Vessel:
    """Hull, propeller, rudder, actuator and windage data (KCS at Fn 0.26 by default).

    Every field is a float leaf, so a batch of vessels vmaps like data. Dimensional fields are in SI
    units; the rest are the spec's non-dimensional coefficients.
    """

    L: float = 230.0  # m, length between perpendiculars
    B: float = 32.2  # m
    d: float = 10.8  # m, draught
    Cb: float = 0.651
    g: float = 9.80665
    Fn: float = 0.26  # design Froude number: U_des = Fn·sqrt(g·L)
    xG: float = -3.404  # m
    kzz: float = 0.25  # yaw radius of gyration / L
    mx_vol: float = 1790.85  # added mass in surge, m³ (mass / rho)
    my_vol: float = 44324.18  # added mass in sway, m³
    Jzz_vol: float = 140067300.0  # added yaw inertia, m⁵
    # Hull derivatives.
    X0: float = -0.0167
    Xbb: float = -0.0549
    Xbr_my: float = -0.1084
    Xrr: float = -0.0120
    Xbbbb: float = -0.0417
    Yb: float = 0.2252
    Yr_mx: float = 0.0398
    Ybbb: float = 1.7179
    Ybbr: float = -0.4832
    Ybrr: float = 0.8341
    Yrrr: float = -0.0050
    Nb: float = 0.1111
    Nr: float = -0.0465
    Nbbb: float = 0.1752
    Nbbr: float = -0.6168
    Nbrr: float = 0.0512
    Nrrr: float = -0.0387
    # Propeller (fixed rpm).
    n_rps: float = 115.5 / 60.0
    Dp: float = 7.9
    one_minus_wP: float = 0.645
    one_minus_tP: float = 0.793
    kt0: float = 0.5228
    kt1: float = -0.4390
    kt2: float = -0.0609
    # Rudder.
    eps: float = 0.956
    eta: float = 0.7979
    kappa: float = 0.633
    xP: float = -0.4565
    xR: float = -0.5
    one_minus_tR: float = 0.742
    aH: float = 0.361
    xH: float = -0.436
    AR_over_Ld: float = 1.0 / 54.86
    rudder_aspect: float = 2.164
    lR: float = -0.755
    gammaR_pos: float = 0.492
    gammaR_neg: float = 0.338
    # Rudder actuator: T_R·delta_dot + delta = delta_c, |delta_dot| <= rate (deg/s full scale).
    T_rudder: float = 0.1
    rudder_rate_deg_s: float = 5.0
    # Windage.
    Ax: float = 0.1064
    Ay: float = 0.7601
    rho: float = 1025.0
    rho_air: float = 1.225
    L_oa: float = 1.0


KCS = Vessel()


class Derived(NamedTuple):
    """Quantities derived from a :class:`Vessel` once per call (scalars, constant-folded by XLA)."""

    U_des: jax.Array
    inv_m11: jax.Array  # 1 / (m' + m_x')
    m: jax.Array  # m'
    mxG: jax.Array  # m'·x_G'
    Minv22: jax.Array  # inverse of the 2x2 sway-yaw block
    Minv23: jax.Array
    Minv33: jax.Array
    kp_J: jax.Array  # J = kp_J · u
    xp_scale: jax.Array  # X_P = xp_scale · K_T
    c2: jax.Array  # (u/J)² · 8/pi, for the singularity-free slipstream term
    rudder_gain: jax.Array  # (A_R/(L d)) · f_alpha
    rudder_rate: jax.Array  # non-dimensional max |delta_dot|
    air: jax.Array  # rho_a / rho


def derive(vessel: Vessel) -> Derived:
    """Non-dimensional masses, inverse mass matrix and grouped constants of ``vessel``."""
    v = vessel
    U = v.Fn * jnp.sqrt(v.g * v.L)
    N = 0.5 * v.L**2 * v.d
    m = v.Cb * v.L * v.B * v.d / N
    mx = v.mx_vol / N
    my = v.my_vol / N
    Jzz = v.Jzz_vol / (0.5 * v.L**4 * v.d)
    xG = v.xG / v.L
    Izz = m * v.kzz**2 + m * xG**2
    a, b, c = m + my, m * xG, Izz + Jzz  # sway-yaw block [[a, b], [b, c]]
    det = a * c - b * b
    kp_J = U * v.one_minus_wP / (v.n_rps * v.Dp)
    f_alpha = 6.13 * v.rudder_aspect / (2.25 + v.rudder_aspect)
    return Derived(
        U_des=U,
        inv_m11=1.0 / (m + mx),
        m=m,
        mxG=m * xG,
        Minv22=c / det,
        Minv23=-b / det,
        Minv33=a / det,
        kp_J=kp_J,
        xp_scale=v.one_minus_tP * v.Dp**4 * v.n_rps**2 / (0.5 * v.L * v.d * U**2),
        c2=8.0 / (math.pi * kp_J**2),
        rudder_gain=v.AR_over_Ld * f_alpha,
        rudder_rate=v.rudder_rate_deg_s * (math.pi / 180.0) * v.L / U,
        air=v.rho_air / v.rho,
    )


def _accelerations(u, v, r, cpsi, spsi, delta, wind_speed, wind_dir, vessel: Vessel, k: Derived):
    """(u_dot, v_dot, r_dot) from hull, propeller, rudder, Coriolis and wind forces (elementwise)."""
    p = vessel
    beta = jnp.arctan2(-v, u)
    b2 = beta * beta
    r2 = r * r
    # Hull.
    XH = p.X0 * u * u + p.Xbb * b2 + p.Xbr_my * beta * r + p.Xrr * r2 + p.Xbbbb * b2 * b2
    YH = p.Yb * beta + p.Yr_mx * r + beta * (p.Ybbb * b2 + p.Ybbr * beta * r + p.Ybrr * r2) + p.Yrrr * r2 * r
    NH = p.Nb * beta + p.Nr * r + beta * (p.Nbbb * b2 + p.Nbbr * beta * r + p.Nbrr * r2) + p.Nrrr * r2 * r
    # Propeller: J = kp_J·u, K_T(J).
    J = k.kp_J * u
    KT = p.kt0 + J * (p.kt1 + p.kt2 * J)
    XP = k.xp_scale * KT
    # Rudder inflow. u·sqrt(1 + 8K_T/(pi J²)) = sqrt(u² + c2·K_T) because u/J is a constant: no 0/0 at
    # small u. The same identity pulls u inside the outer sqrt (valid for u >= 0, the envelope).
    slip = u + p.kappa * (jnp.sqrt(u * u + k.c2 * KT) - u)
    uR = p.eps * p.one_minus_wP * jnp.sqrt(p.eta * slip * slip + (1.0 - p.eta) * u * u)
    betaP = beta - p.xP * r
    gammaR = jnp.where(betaP > 0, p.gammaR_pos, p.gammaR_neg)
    vR = gammaR * (v + p.lR * r)
    UR = jnp.sqrt(uR * uR + vR * vR)
    sd, cd = jnp.sin(delta), jnp.cos(delta)
    # U_R²·sin(alpha_R), alpha_R = delta - atan2(-v_R, u_R), expanded without the atan2.
    FN = k.rudder_gain * UR * (uR * sd + vR * cd)
    XR = -p.one_minus_tR * FN * sd
    YR = -(1.0 + p.aH) * FN * cd
    NR = -(p.xR + p.aH * p.xH) * FN * cd
    # Coriolis / centripetal.
    XC = k.m * v * r + k.mxG * r2
    YC = -k.m * u * r
    NC = -k.mxG * u * r
    # Wind, applied only when there is wind (authors' model). cos/sin gamma_w·U_wr² = -u_rw·U_wr, ...
    cw, sw = jnp.cos(wind_dir), jnp.sin(wind_dir)
    urw = u - wind_speed * (cw * cpsi + sw * spsi)  # u_w = V_w cos(beta_w - psi)
    vrw = v - wind_speed * (sw * cpsi - cw * spsi)  # v_w = V_w sin(beta_w - psi)
    Uwr = jnp.sqrt(urw * urw + vrw * vrw)
    on = jnp.where(wind_speed > 0, k.air * Uwr, 0.0)
    XW = -p.Ax * urw * on
    YW = -p.Ay * vrw * on
    NW = 0.5 * p.Ay * p.L_oa * (-vrw) * on

    X = XH + XR + XP + XC + XW
    Y = YH + YR + YC + YW
    Nz = NH + NR + NC + NW
    return X * k.inv_m11, k.Minv22 * Y + k.Minv23 * Nz, k.Minv23 * Y + k.Minv33 * Nz


def rudder_response(delta0, delta_c, t, vessel: Vessel = KCS, k: Derived | None = None):
    """Exact ``delta(t)`` of ``T_R·delta_dot + delta = delta_c`` with ``|delta_dot| <= rate``.

    ``delta_c`` is held from ``delta(0) = delta0``: the rudder slews at the rate limit until the
    remaining error is ``T_R·rate``, then decays exponentially. Elementwise; angles in rad.
    """
    k = derive(vessel) if k is None else k
    T = vessel.T_rudder
    band = T * k.rudder_rate  # error below which the linear lag is not rate limited
    e0 = delta_c - delta0
    s = jnp.sign(e0)
    ae0 = jnp.abs(e0)
    t1 = jnp.maximum(ae0 - band, 0.0) / k.rudder_rate
    e1 = jnp.minimum(ae0, band)
    slewing = delta0 + s * k.rudder_rate * t
    decaying = delta_c - s * e1 * jnp.exp(-jnp.maximum(t - t1, 0.0) / T)
    return jnp.where(t < t1, slewing, decaying)


def rudder_rate(delta, delta_c, vessel: Vessel = KCS, k: Derived | None = None):
    """``delta_dot`` of the rate-limited actuator (the ODE form of :func:`rudder_response`)."""
    k = derive(vessel) if k is None else k
    return jnp.clip((delta_c - delta) / vessel.T_rudder, -k.rudder_rate, k.rudder_rate)


def derivatives_soa(u, v, r, x, y, psi, delta, delta_c, wind_speed=0.0, wind_dir=0.0, vessel: Vessel = KCS):
    """Time derivatives of the seven state components given as separate arrays (any shape)."""
    k = derive(vessel)
    delta_c = jnp.clip(delta_c, -MAX_RUDDER, MAX_RUDDER)
    cpsi, spsi = jnp.cos(psi), jnp.sin(psi)
    du, dv, dr = _accelerations(u, v, r, cpsi, spsi, delta, wind_speed, wind_dir, vessel, k)
    dx = u * cpsi - v * spsi
    dy = u * spsi + v * cpsi
    return du, dv, dr, dx, dy, r, rudder_rate(delta, delta_c, vessel, k)


def step_soa(
    u, v, r, x, y, psi, delta, delta_c, wind_speed=0.0, wind_dir=0.0, vessel: Vessel = KCS,
    dt: float = DT, substeps: int = DEFAULT_SUBSTEPS,
):
    """One step of length ``dt`` with ``delta_c`` held: exact rudder, RK4 with ``substeps`` sub-steps.

    Components are separate arrays of one broadcastable shape; returns the seven new components.
    ``substeps`` is static (a Python int).
    """
    if int(substeps) < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    k = derive(vessel)
    delta_c = jnp.clip(delta_c, -MAX_RUDDER, MAX_RUDDER)
    h = dt / substeps
    cw_args = (wind_speed, wind_dir, vessel, k)

    def f(t, s):
        su, sv, sr, spsi_ = s[0], s[1], s[2], s[5]
        d = rudder_response(delta, delta_c, t, vessel, k)
        c, sn = jnp.cos(spsi_), jnp.sin(spsi_)
        du, dv, dr = _accelerations(su, sv, sr, c, sn, d, *cw_args)
        return (du, dv, dr, su * c - sv * sn, su * sn + sv * c, sr)

    s = (u, v, r, x, y, psi)
    for i in range(int(substeps)):  # static unroll: substeps is small and fixed
        t0 = i * h
        k1 = f(t0, s)
        k2 = f(t0 + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(s, k1)))
        k3 = f(t0 + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(s, k2)))
        k4 = f(t0 + h, tuple(a + h * b for a, b in zip(s, k3)))
        s = tuple(a + (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))
    return (*s, rudder_response(delta, delta_c, dt, vessel, k))


def _unpack(state):
    state = jnp.asarray(state)
    if state.shape[-1:] != (STATE_DIM,):
        raise ValueError(f"state must have shape (..., 7) [u, v, r, x, y, psi, delta], got {state.shape}")
    return [state[..., i] for i in range(STATE_DIM)]


def _is_concrete(*xs) -> bool:
    return not any(isinstance(a, jax.core.Tracer) for a in jax.tree_util.tree_leaves(xs))


def check_envelope(state, delta_c=0.0, wind_speed=0.0) -> None:
    """Raise ``ValueError`` naming the first quantity outside the operating envelope.

    Only concrete (non-traced) inputs are checked: this is the Python-boundary guard; inside jit the
    functions are total and finite over the envelope.
    """
    s = np.asarray(state, dtype=np.float64)
    if s.shape[-1:] != (STATE_DIM,):
        raise ValueError(f"state must have shape (..., 7) [u, v, r, x, y, psi, delta], got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("state contains NaN or Inf")
    checks = {
        "u": s[..., 0], "v": s[..., 1], "r": s[..., 2], "delta": s[..., 6],
        "wind_speed": np.asarray(wind_speed, dtype=np.float64),
    }
    tol = 1e-6
    for name, val in checks.items():
        lo, hi = ENVELOPE[name]
        if np.any(val < lo - tol) or np.any(val > hi + tol):
            bad = float(val.flat[np.argmax((val < lo - tol) | (val > hi + tol))])
            raise ValueError(f"{name} = {bad:.6g} is outside the operating envelope [{lo:.6g}, {hi:.6g}]")
    dc = np.asarray(delta_c, dtype=np.float64)
    if not np.all(np.isfinite(dc)):
        raise ValueError("delta_c contains NaN or Inf")
    if not np.all(np.isfinite(np.asarray(wind_speed, dtype=np.float64))):
        raise ValueError("wind_speed contains NaN or Inf")


@jax.jit
def _derivatives_jit(state, delta_c, wind_speed, wind_dir, vessel):
    out = derivatives_soa(*_unpack(state), delta_c, wind_speed, wind_dir, vessel)
    return jnp.stack(jnp.broadcast_arrays(*out), axis=-1)


@jax.jit(static_argnames=("substeps",))
def _step_jit(state, delta_c, wind_speed, wind_dir, vessel, dt, substeps):
    out = step_soa(*_unpack(state), delta_c, wind_speed, wind_dir, vessel, dt, substeps)
    return jnp.stack(jnp.broadcast_arrays(*out), axis=-1)


def derivatives(state, delta_c, wind_speed=0.0, wind_dir=0.0, vessel: Vessel = KCS):
    """State derivative ``s_dot`` (shape of ``state``, ``(..., 7)``) for commanded rudder ``delta_c``.

    Jittable and vmappable; concrete inputs outside the operating envelope raise ``ValueError``.
    """
    if _is_concrete(state, wind_speed):
        check_envelope(state, delta_c, wind_speed)
    return _derivatives_jit(jnp.asarray(state, jnp.float32) if _is_concrete(state) else state,
                            delta_c, wind_speed, wind_dir, vessel)


def step(state, delta_c, wind_speed=0.0, wind_dir=0.0, vessel: Vessel = KCS, dt: float = DT,
         substeps: int = DEFAULT_SUBSTEPS):
    """The state after one environment step (``dt`` = 0.3) with ``delta_c`` held.

    ``state`` has shape ``(..., 7)``; ``delta_c`` (rad), ``wind_speed`` (U_des) and ``wind_dir`` (rad)
    broadcast against its leading axes. Jittable and vmappable; concrete inputs outside the operating
    envelope raise ``ValueError``.
    """
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    if _is_concrete(state, wind_speed):
        check_envelope(state, delta_c, wind_speed)
        state = jnp.asarray(state, jnp.float32)
    return _step_jit(state, delta_c, wind_speed, wind_dir, vessel, dt, int(substeps))


def initial_state(x0=0.0, y0=0.0, psi0=0.0):
    """Straight running at design speed: ``[1, 0, 0, x0, y0, psi0, 0]`` (float32, shape (7,))."""
    z = jnp.zeros_like(jnp.asarray(psi0, jnp.float32))
    return jnp.stack([z + 1.0, z, z, z + x0, z + y0, z + psi0, z], axis=-1)
