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
over all seven states has to step across. RK4 takes ``DEFAULT_SUBSTEPS`` sub-steps per step, more for a
ship whose state is stiff (large drift at low speed), so that the step stays finite over the whole
operating envelope (see :func:`step_soa`).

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
# Default accuracy, measured against the float64 DOP853 oracle (tests/test_dynamics_accuracy.py;
# float32 `step`; worst of the ±35° turning circles (advance, transfer, tactical diameter) and the
# 10/10, 20/20 zig-zags starting to either side (1st and 2nd overshoot); criteria 0.5 % and 0.5°):
#   substeps  turning circle  zig-zag overshoot            x, y, psi after 100 steps vs spec
#   1         0.031 %         6.6° (rudder switches a step  6.7e-4
#                             early/late: heading off ~0.2° at a near-threshold crossing)
#   2         0.0050 %        0.015°                        1.2e-4
#   4         0.0009 %        0.0045°                       2.2e-5
# 1 fails the zig-zag criterion, so 2 is the smallest count that meets both (with >= 30x margin).
DEFAULT_SUBSTEPS = 2
"""RK4 sub-steps per 0.3 step at the default accuracy (more where the state is stiff, see step_soa)."""
MAX_RUDDER = math.radians(35.0)
MAX_SUBSTEPS = 256
"""Cap of the sub-step count per step that :func:`step_soa` takes for stiff states."""
STABLE_H_RHO = 2.0
"""Target ``h · rho`` per RK4 sub-step (RK4 is stable to ``h·|lambda| = 2.785`` on the real axis)."""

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
    # Python floats (the default vessel) stay float64 until XLA rounds each constant once.
    root = math.sqrt(v.g * v.L) if isinstance(v.g * v.L, (int, float)) else jnp.sqrt(v.g * v.L)
    U = v.Fn * root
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


# --- Vectorisable float32 transcendentals -------------------------------------------------------
# XLA:CPU lowers sin, cos and atan2 to scalar libm calls (sinf, sincosf, atan2f) inside otherwise
# AVX-vectorised loop fusions, and XLA duplicates cheap producers into every consumer fusion, so the
# original step spent ~75 % of its time in ~330 scalar libm calls per ship-step. These Cephes-style
# polynomial kernels are built from mul/add/select only, so they vectorise; their float32 error is
# ~1 ulp (sin/cos <= 8e-8 abs for |x| <= 200, atan2 <= 2.7e-7 abs, about jnp's own). float64 inputs
# (jax_enable_x64) fall back to the jnp functions so double-precision runs stay double-precision.
_PIO2_1, _PIO2_2, _PIO2_3 = 1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8  # Cody-Waite pi/2


def _is_f64(x) -> bool:
    return jnp.result_type(x) == jnp.float64


def _sincos(x):
    """``(sin x, cos x)`` elementwise (rad): quadrant reduction + minimax polynomials on ±pi/4."""
    x = jnp.asarray(x)
    if _is_f64(x):
        return jnp.sin(x), jnp.cos(x)
    x = x.astype(jnp.result_type(x, jnp.float32))
    n = jnp.round(x * (2.0 / math.pi))
    t = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3  # |t| <= pi/4
    z = t * t
    s = ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1) * z * t + t
    c = ((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2) * z * z - 0.5 * z + 1.0
    q = n.astype(jnp.int32)
    odd = (q & 1) == 1
    sn = jnp.where(odd, c, s)
    cs = jnp.where(odd, s, c)
    return jnp.where((q & 2) == 2, -sn, sn), jnp.where(((q + 1) & 2) == 2, -cs, cs)


def _atan2(y, x):
    """``atan2(y, x)`` elementwise (rad, in [-pi, pi]; 0 at the origin), one division, no libm."""
    if _is_f64(y) or _is_f64(x):
        return jnp.arctan2(y, x)
    ax, ay = jnp.abs(x), jnp.abs(y)
    hi, lo = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    mid = lo > 0.41421356237309503 * hi  # reduce [tan(pi/8), 1] to |t| <= tan(pi/8) around pi/4
    t = jnp.where(mid, lo - hi, lo) / jnp.where(mid, lo + hi, jnp.where(hi == 0, 1.0, hi))
    z = t * t
    a = (((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1) * z * t + t
    a = jnp.where(mid, a + math.pi / 4, a)
    a = jnp.where(ay > ax, math.pi / 2 - a, a)
    a = jnp.where(x < 0, math.pi - a, a)
    return jnp.where(y < 0, -a, a)


def _accelerations(u, v, r, cpsi, spsi, sd, cd, wind_speed, cw, sw, vessel: Vessel, k: Derived):
    """(u_dot, v_dot, r_dot) from hull, propeller, rudder, Coriolis and wind forces (elementwise).

    Takes cos/sin of the heading ``(cpsi, spsi)``, of the rudder angle ``(cd, sd)`` and of the wind
    direction ``(cw, sw)`` precomputed, so a step evaluates each of them only where it changes.
    """
    p = vessel
    beta = _atan2(-v, u)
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


def _stiffness(u, v, r, sd, cd, wind_speed, vessel: Vessel, k: Derived):
    """Bound (1/time, elementwise) on the spectral radius of the (u, v, r, psi) Jacobian.

    The infinity norm (max row sum) of the analytic Jacobian ``d(u_dot, v_dot, r_dot)/d(u, v, r, psi)``
    of the hull, propeller, rudder (``gamma_R`` held), Coriolis and wind terms after a diagonal
    similarity scaling of r, with the wind partials bounded by ``2·(rho_a/rho)·A·U_wr·(1, 1, V_w)``
    and ``|d psi_dot/d r| = 1``. At large drift or low speed the hull's cubic terms make the sway/yaw
    modes fast (|lambda| up to ~180 in the envelope corners, ~4 in a 35° turn at design speed), and a
    fixed 0.15 RK4 sub-step diverges there. Checked against finite-difference Jacobians of the float64
    oracle: ``rho >= |lambda|max`` and ``rho ~ 1.5 |lambda|max`` typically.
    """
    p = vessel
    D = jnp.maximum(u * u + v * v, 1e-12)
    beta = _atan2(-v, u)
    bu, bv = v / D, -u / D  # d beta / du, d beta / dv
    b2, r2, br = beta * beta, r * r, beta * r
    XHb = 2.0 * p.Xbb * beta + p.Xbr_my * r + 4.0 * p.Xbbbb * b2 * beta
    XHr = p.Xbr_my * beta + 2.0 * p.Xrr * r
    YHb = p.Yb + 3.0 * p.Ybbb * b2 + 2.0 * p.Ybbr * br + p.Ybrr * r2
    YHr = p.Yr_mx + p.Ybbr * b2 + 2.0 * p.Ybrr * br + 3.0 * p.Yrrr * r2
    NHb = p.Nb + 3.0 * p.Nbbb * b2 + 2.0 * p.Nbbr * br + p.Nbrr * r2
    NHr = p.Nr + p.Nbbr * b2 + 2.0 * p.Nbrr * br + 3.0 * p.Nrrr * r2
    # Propeller and rudder inflow.
    J = k.kp_J * u
    KT = p.kt0 + J * (p.kt1 + p.kt2 * J)
    dKT = k.kp_J * (p.kt1 + 2.0 * p.kt2 * J)
    root = jnp.sqrt(u * u + k.c2 * KT)
    slip = u + p.kappa * (root - u)
    dslip = 1.0 - p.kappa + p.kappa * (u + 0.5 * k.c2 * dKT) / jnp.maximum(root, 1e-12)
    q = jnp.sqrt(p.eta * slip * slip + (1.0 - p.eta) * u * u)
    uR = p.eps * p.one_minus_wP * q
    duR = p.eps * p.one_minus_wP * (p.eta * slip * dslip + (1.0 - p.eta) * u) / jnp.maximum(q, 1e-12)
    gammaR = jnp.where(beta - p.xP * r > 0, p.gammaR_pos, p.gammaR_neg)
    vR = gammaR * (v + p.lR * r)
    UR = jnp.maximum(jnp.sqrt(uR * uR + vR * vR), 1e-12)
    lift = uR * sd + vR * cd
    dFu = k.rudder_gain * (uR / UR * lift + UR * sd) * duR  # dF_N/du
    dFv = k.rudder_gain * (vR / UR * lift + UR * cd) * gammaR  # dF_N/dv; dF_N/dr = l_R · dF_N/dv
    cX, cY, cN = -p.one_minus_tR * sd, -(1.0 + p.aH) * cd, -(p.xR + p.aH * p.xH) * cd
    # Wind partial bound (only when there is wind): |d(x_rw·U_wr)/d(u, v, psi)| <= 2·U_wr·(1, 1, V_w).
    Uwr_max = jnp.abs(wind_speed) + jnp.sqrt(u * u + v * v)
    w = jnp.where(wind_speed > 0, 2.0 * k.air * Uwr_max, 0.0)
    wpsi = 1.0 + jnp.abs(wind_speed)
    # Signed dF/d(u, v, r) for X, Y, N (the wind enters as a separate non-negative bound).
    Xu = 2.0 * p.X0 * u + XHb * bu + k.xp_scale * dKT + cX * dFu
    Xv = XHb * bv + k.m * r + cX * dFv
    Xr = XHr + k.m * v + 2.0 * k.mxG * r + cX * p.lR * dFv
    Yu, Yv, Yr = YHb * bu - k.m * r + cY * dFu, YHb * bv + cY * dFv, YHr - k.m * u + cY * p.lR * dFv
    Nu, Nv, Nr = NHb * bu - k.mxG * r + cN * dFu, NHb * bv + cN * dFv, NHr - k.mxG * u + cN * p.lR * dFv
    # Jacobian of the accelerations: the inverse mass matrix times dF.
    Juu, Juv, Jur = k.inv_m11 * Xu, k.inv_m11 * Xv, k.inv_m11 * Xr
    Jvu, Jvv, Jvr = (k.Minv22 * Yu + k.Minv23 * Nu, k.Minv22 * Yv + k.Minv23 * Nv, k.Minv22 * Yr + k.Minv23 * Nr)
    Jru, Jrv, Jrr = (k.Minv23 * Yu + k.Minv33 * Nu, k.Minv23 * Yv + k.Minv33 * Nv, k.Minv23 * Yr + k.Minv33 * Nr)
    wX = k.inv_m11 * p.Ax * w
    wY = jnp.abs(k.Minv22) * p.Ay * w + jnp.abs(k.Minv23) * 0.5 * p.Ay * p.L_oa * w
    wN = jnp.abs(k.Minv23) * p.Ay * w + jnp.abs(k.Minv33) * 0.5 * p.Ay * p.L_oa * w
    # The spectral radius is similarity invariant: scale the r coordinate by c (one Osborne
    # balancing step, |J_vr|·c = |J_rv|/c) before taking the infinity norm, which is otherwise
    # dominated by the large yaw row of this strongly non-normal matrix. psi only enters via wind.
    ab = jnp.abs
    c = jnp.sqrt(jnp.maximum(ab(Jrv) + ab(Jru), 1e-12) / jnp.maximum(ab(Jvr) + ab(Jur), 1e-12))
    c = jnp.clip(c, 1e-3, 1e3)
    # psi is scaled like r, so the psi_dot = r row sums to 1.
    row_u = ab(Juu) + ab(Juv) + ab(Jur) * c + wX * (2.0 + wpsi * c)
    row_v = ab(Jvu) + ab(Jvv) + ab(Jvr) * c + wY * (2.0 + wpsi * c)
    row_r = (ab(Jru) + ab(Jrv)) / c + ab(Jrr) + wN * (2.0 / c + wpsi)
    return jnp.maximum(jnp.maximum(row_u, row_v), jnp.maximum(row_r, 1.0))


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
    spsi, cpsi = _sincos(psi)
    sd, cd = _sincos(delta)
    sw, cw = _sincos(wind_dir)
    du, dv, dr = _accelerations(u, v, r, cpsi, spsi, sd, cd, wind_speed, cw, sw, vessel, k)
    dx = u * cpsi - v * spsi
    dy = u * spsi + v * cpsi
    return du, dv, dr, dx, dy, r, rudder_rate(delta, delta_c, vessel, k)


_RK4_W = (1.0, 2.0, 2.0, 1.0)  # stage weights (times h/6)
_RK4_A = (0.5, 0.5, 1.0, 0.0)  # next stage's increment along this stage's slope (fractions of h)


def step_soa(
    u, v, r, x, y, psi, delta, delta_c, wind_speed=0.0, wind_dir=0.0, vessel: Vessel = KCS,
    dt: float = DT, substeps: int = DEFAULT_SUBSTEPS,
):
    """One step of length ``dt`` with ``delta_c`` held: exact rudder, RK4 with at least ``substeps``.

    Components are separate arrays of one broadcastable shape; returns the seven new components.
    ``substeps`` (a static Python int) is the sub-step count where the dynamics are not stiff: a
    sub-step is ``h = dt/substeps`` unless the :func:`_stiffness` bound ``rho`` of the state at its
    start asks for less, in which case the rest of the step is split into equal sub-steps with
    ``h·rho <= STABLE_H_RHO`` (at most ``MAX_SUBSTEPS`` per step). This keeps the explicit RK4 inside
    its stability region at large drift or low speed, where the hull's cubic terms make the sway and
    yaw modes fast; in the turning circles and zig-zags of the accuracy tests every ship takes exactly
    ``substeps`` sub-steps. The rudder angle at each stage time comes from :func:`rudder_response`.

    Implementation: a ``while_loop`` over sub-steps (until every ship of the batch has reached
    ``dt``; finished ships are frozen) around a ``fori_loop`` over the four RK4 stages. One derivative
    evaluation per loop body stops XLA:CPU from re-computing the cheap parts of earlier stages inside
    every later fusion (the statically unrolled form was ~2x slower and 3-5x slower to compile).
    Dynamic trip count: forward-mode differentiable, not reverse-mode.
    """
    if int(substeps) < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    k = derive(vessel)
    substeps = int(substeps)
    dtype = jnp.result_type(u, v, r, x, y, psi, delta, jnp.float32)
    shape = jnp.broadcast_shapes(*(jnp.shape(a) for a in (u, v, r, x, y, psi, delta, delta_c, wind_speed, wind_dir)))
    s0 = tuple(jnp.broadcast_to(jnp.asarray(a, dtype), shape) for a in (u, v, r, x, y, psi))
    delta = jnp.broadcast_to(jnp.asarray(delta, dtype), shape)
    delta_c = jnp.clip(delta_c, -MAX_RUDDER, MAX_RUDDER)
    sw, cw = _sincos(wind_dir)
    dt = jnp.asarray(dt, dtype)
    h_nominal = dt / substeps
    w_st, a_st = (jnp.asarray(t, dtype) for t in (_RK4_W, _RK4_A))

    def f(rudder_sc, s):
        su, sv, sr, spsi_ = s[0], s[1], s[2], s[5]
        sn, c = _sincos(spsi_)
        sd, cd = rudder_sc
        du, dv, dr = _accelerations(su, sv, sr, c, sn, sd, cd, wind_speed, cw, sw, vessel, k)
        return (du, dv, dr, su * c - sv * sn, su * sn + sv * c, sr)

    def substep(carry):
        base, t_done, done, count = carry
        sd, cd = _sincos(rudder_response(delta, delta_c, t_done, vessel, k))
        rho = _stiffness(base[0], base[1], base[2], sd, cd, wind_speed, vessel, k)
        rem = dt - t_done
        h_max = jnp.minimum(h_nominal, STABLE_H_RHO / rho)
        pieces = jnp.ceil(rem / h_max - 1e-3)  # the tolerance keeps rem = m·h_nominal at m pieces
        last = (pieces <= 1.0) | (count >= MAX_SUBSTEPS - 1) | ~jnp.isfinite(pieces)
        h = jnp.where(last, rem, rem / pieces)

        # sin/cos of the exact rudder angle at the three distinct stage times t0, t0 + h/2, t0 + h.
        mid = _sincos(rudder_response(delta, delta_c, t_done + 0.5 * h, vessel, k))
        end = _sincos(rudder_response(delta, delta_c, t_done + h, vessel, k))

        def stage(st, sc):
            cur, acc = sc
            rsc = tuple(jnp.where(st == 0, a, jnp.where(st == 3, c, b)) for a, b, c in zip((sd, cd), mid, end))
            slope = f(rsc, cur)
            acc = tuple(a + w_st[st] * b for a, b in zip(acc, slope))
            cur = tuple(b + a_st[st] * h * sl for b, sl in zip(base, slope))
            return cur, acc

        zeros = tuple(jnp.zeros_like(a) for a in base)
        _, acc = jax.lax.fori_loop(0, 4, stage, (base, zeros))
        base = tuple(jnp.where(done, b, b + (h / 6.0) * a) for b, a in zip(base, acc))
        return base, jnp.where(done, t_done, t_done + h), done | last, count + 1

    t0 = jnp.zeros_like(s0[0])  # *_like keeps shard_map's varying-axis type of the inputs
    carry = (s0, t0, jnp.zeros_like(t0, dtype=bool), jnp.int32(0))
    s, _, _, _ = jax.lax.while_loop(lambda c: ~jnp.all(c[2]), substep, carry)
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
