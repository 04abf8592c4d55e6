"""Plant aerodynamics: body and rotor drag, Dryden turbulence, ground effect, and rotor
thrust limited by the battery. The coefficients live in flightstack/model/m4.py (AERO).

The plant calls `Aerodynamics.apply` once per physics step, before it applies the rotor
thrusts; everything here is added as world-frame forces at the base and rotor links, and
the battery limit clips the rotors' commanded and actual thrust in place.

Air-relative velocity = link velocity - (mean wind + turbulence). The base's linear
velocity stands for every link's (the rotor-arm rotation term is < 1 m/s at the rates the
vehicle flies and is left out to keep the per-step cost small).

Turbulence and the battery limit change slowly, so they are updated every UPDATE_STEPS
physics steps (100 Hz at the 1 kHz plant; the fastest Dryden pole, V / L_w at 3 m and
15 m/s, is 5 rad/s) and held in between.
"""
from __future__ import annotations

import math

import numpy as np

from flightstack.model.drag import body_drag, rotor_drag, rotor_drag_coeff
from flightstack.model.m4 import AERO, N_ROTORS, AeroCoefficients, M4Model, battery_thrust_scale
from sitl import frames

UPDATE_STEPS = 10
FT = 0.3048
# MIL-F-8785C low-altitude model: valid from 10 ft to 1000 ft above ground; below, the
# scale lengths are held at their 10 ft values.
H_MIN_M, H_MAX_M = 10 * FT, 1000 * FT
# Frozen turbulence is carried past the vehicle at its airspeed; in hover that tends to
# zero, so it is floored (the field then drifts by at 1 m/s).
V_MIN_M_S = 1.0
# What the model supports (scenario validation refuses more): MIL-HDBK-1797 "severe"
# low-altitude turbulence is sigma_u ~ 4-5 m/s near the ground; a mean wind above 20 m/s is
# beyond the vehicle's flight envelope, and a mean vertical wind is not part of Dryden's
# (horizontal) boundary-layer picture beyond small values.
GUST_STD_MAX_M_S = 5.0
WIND_HORIZONTAL_MAX_M_S = 20.0
WIND_VERTICAL_MAX_M_S = 2.0


def dryden_scales(h_m: float, sigma_u: float) -> tuple[float, float, float, float, float]:
    """MIL-F-8785C low altitude: (L_u = L_v, L_w, sigma_u = sigma_v, sigma_w) in m, m/s for
    height h (clamped to 10..1000 ft) and horizontal intensity sigma_u. Returns
    (L_uv, L_w, sigma_uv, sigma_w, h_used)."""
    h_ft = min(max(h_m, H_MIN_M), H_MAX_M) / FT
    base = 0.177 + 0.000823 * h_ft
    L_uv = h_ft / base ** 1.2 * FT
    L_w = h_ft * FT
    sigma_w = sigma_u * base ** 0.4  # sigma_u / sigma_w = 1 / base^0.4
    return L_uv, L_w, sigma_u, sigma_w, h_ft * FT


def dryden_psd(omega: np.ndarray, sigma: float, L: float, V: float, longitudinal: bool) -> np.ndarray:
    """One-sided Dryden PSD over temporal frequency omega (rad/s), (m/s)^2 / (rad/s)."""
    T = L / V
    x2 = (T * omega) ** 2
    if longitudinal:
        return sigma ** 2 * 2 * T / math.pi / (1 + x2)
    return sigma ** 2 * T / math.pi * (1 + 3 * x2) / (1 + x2) ** 2


class DrydenTurbulence:
    """Dryden gusts (u longitudinal, v lateral, w vertical) from one seeded generator.

    u: first-order Gauss-Markov, exact discretisation. v, w: (1 + sqrt3 T s) / (1 + T s)^2
    realised as p = white / (1 + T s), q = p / (1 + T s), y = G (sqrt3 p + (1 - sqrt3) q) with
    G = sigma sqrt(T), which has the Dryden spectrum and variance sigma^2."""

    def __init__(self, sigma_u_m_s: float, rng: np.random.Generator, dt_s: float):
        self.sigma_u = float(sigma_u_m_s)
        self.rng = rng
        self.dt = float(dt_s)
        self._noise = np.empty((0, 3))
        self._k = 0
        self.u = 0.0
        self._p = [0.0, 0.0]  # v, w first stages (unit-intensity white through 1/(1+Ts))
        self._q = [0.0, 0.0]
        self._started = False

    def _draw(self) -> np.ndarray:
        if self._k >= len(self._noise):
            self._noise = self.rng.standard_normal((1024, 3))
            self._k = 0
        n = self._noise[self._k]
        self._k += 1
        return n

    def step(self, h_m: float, V_m_s: float) -> tuple[float, float, float]:
        """Advance dt at height h and airspeed V; returns (u, v, w) gust, m/s."""
        L_uv, L_w, s_uv, s_w, _ = dryden_scales(h_m, self.sigma_u)
        V = max(V_m_s, V_MIN_M_S)
        n = self._draw()
        out = []
        Tu = L_uv / V
        au = math.exp(-self.dt / Tu)
        if not self._started:  # start in the stationary distribution, not at rest
            self.u = s_uv * n[0]
            for k, T in enumerate((L_uv / V, L_w / V)):
                self._p[k] = self.rng.standard_normal() / math.sqrt(2 * T)
                self._q[k] = self._p[k]
            self._started = True
        else:
            self.u = au * self.u + s_uv * math.sqrt(1 - au * au) * n[0]
        out.append(self.u)
        for k, (T, s) in enumerate(((L_uv / V, s_uv), (L_w / V, s_w))):
            a = math.exp(-self.dt / T)
            self._q[k] = a * self._q[k] + (1 - a) * self._p[k]
            self._p[k] = a * self._p[k] + math.sqrt((1 - a * a) / (2 * T)) * n[k + 1]
            G = s * math.sqrt(T)
            out.append(G * (math.sqrt(3) * self._p[k] + (1 - math.sqrt(3)) * self._q[k]))
        return out[0], out[1], out[2]


class Aerodynamics:
    def __init__(self, model: M4Model, wind_N=(0.0, 0.0, 0.0), gust_std_m_s: float = 0.0,
                 rng: np.random.Generator | None = None, battery=None,
                 coeffs: AeroCoefficients = AERO, dt_s: float = 0.001):
        check_wind(wind_N, gust_std_m_s)
        if gust_std_m_s > 0 and rng is None:
            raise ValueError("turbulence needs the simulation's generator (rng)")
        self.model, self.c = model, coeffs
        self.wind_N = tuple(float(x) for x in wind_N)
        self._mean_W = tuple(frames.vec_n_to_w(self.wind_N))
        # Gust axes: u along the mean wind (north when calm), v to its right, w down.
        hx, hy = self.wind_N[0], self.wind_N[1]
        norm = math.hypot(hx, hy)
        self._u_dir_N = (hx / norm, hy / norm) if norm > 1e-6 else (1.0, 0.0)
        self.turbulence = (DrydenTurbulence(gust_std_m_s, rng, dt_s * UPDATE_STEPS)
                           if gust_std_m_s > 0 else None)
        self.battery = battery
        self.gust_N = (0.0, 0.0, 0.0)
        self._wind_W = self._mean_W
        self._k = 0
        self._t_hover = model.hover_thrust_N
        self._c_rotor = rotor_drag_coeff(model, coeffs)
        R = model.rotor_radius_m
        self._R = R
        self._ge_cut = 1.0 / (1.0 - (1.0 / 8.0) ** 2)  # gain at z = 2R, subtracted
        self._tmax_rated = model.limits.thrust_max_N
        self.tmax_N = self._tmax_rated
        if battery is not None:
            i_hover = battery.current_a(np.full(N_ROTORS, self._t_hover))
            self._v_rated = battery.terminal_v(i_hover, remaining=1.0)

    def ground_effect_gain(self, z_along_m: float) -> float:
        R = self._R
        if z_along_m >= 2 * R:
            return 1.0
        z = max(z_along_m, 1e-3)
        r = R / (4 * z)
        g = 1.0 / (1.0 - r * r) if r < 0.999 else math.inf
        return min(1.0 + g - self._ge_cut, self.c.ground_effect_max_gain)

    def _update(self, plant, pos, v) -> None:
        if self.turbulence is not None:
            vn = frames.vec_w_to_n_list(v)
            air = math.sqrt(sum((vn[k] - self.wind_N[k]) ** 2 for k in range(3)))
            u, gv, gw = self.turbulence.step(pos[2], air)
            ux, uy = self._u_dir_N
            self.gust_N = (u * ux - gv * uy, u * uy + gv * ux, gw)
            m = self._mean_W
            gW = frames.vec_n_to_w(self.gust_N)
            self._wind_W = (m[0] + gW[0], m[1] + gW[1], m[2] + gW[2])
        if self.battery is not None:
            T = np.array(plant._T) * np.array(plant._eff)
            V = self.battery.terminal_v(self.battery.current_a(T))
            self.tmax_N = self._tmax_rated * battery_thrust_scale(V, self._v_rated, self.c)

    def apply(self, plant, states, pos, q_W, v) -> None:
        """Add this step's aerodynamic forces to the plant's links (world frame)."""
        import pybullet as pb
        if self._k % UPDATE_STEPS == 0:
            self._update(plant, pos, v)
        self._k += 1
        T, Tc, eff, cid, robot = plant._T, plant._T_cmd, plant._eff, plant._cid, plant.robot
        tmax = self.tmax_N
        for i in range(N_ROTORS):
            if Tc[i] > tmax:
                Tc[i] = tmax
            if T[i] > tmax:
                T[i] = tmax
        wx, wy, wz = self._wind_W
        rel = (v[0] - wx, v[1] - wy, v[2] - wz)
        # Body drag, per body axis (FLU here; the areas are symmetric so the flip is moot).
        bx, by, bz = frames.rotate_t_xyzw((-q_W[0], -q_W[1], -q_W[2], q_W[3]), rel)
        F = frames.rotate_t_xyzw(q_W, body_drag(bx, by, bz, self.c))
        WORLD = pb.WORLD_FRAME
        pb.applyExternalForce(robot, -1, F, pos, WORLD, physicsClientId=cid)
        for i in range(N_ROTORS):
            Ti = T[i] * eff[i]
            if Ti <= 0.0:
                continue
            st = states[i]
            nx, ny, nz = frames.z_axis_xyzw(st[1])
            # Rotor drag: against the in-plane air-relative velocity, ~ omega ~ sqrt(T).
            fx, fy, fz = rotor_drag(rel[0], rel[1], rel[2], nx, ny, nz, math.sqrt(Ti), self._c_rotor)
            # Ground effect: extra thrust along the axis when it faces the ground.
            if nz > 0.5 and st[0][2] < 2 * self._R * nz:
                extra = (self.ground_effect_gain(st[0][2] / nz) - 1.0) * Ti
                fx, fy, fz = fx + extra * nx, fy + extra * ny, fz + extra * nz
            pb.applyExternalForce(robot, plant.rotor_idx[i], (fx, fy, fz), st[0], WORLD,
                                  physicsClientId=cid)


class WindError(ValueError):
    """A wind or turbulence setting the model does not support; key names the setting."""

    def __init__(self, key: str, why: str):
        super().__init__(f"{key}: {why}")
        self.key, self.why = key, why


def check_wind(wind_N, gust_std_m_s: float) -> None:
    """Raise WindError naming the setting the model does not support."""
    w = [float(x) for x in wind_N]
    if len(w) != 3 or not all(math.isfinite(x) for x in w):
        raise WindError("wind.N", f"must be 3 finite numbers, got {wind_N!r}")
    if math.hypot(w[0], w[1]) > WIND_HORIZONTAL_MAX_M_S:
        raise WindError("wind.N", f"horizontal mean wind {math.hypot(w[0], w[1]):.1f} m/s is above the "
                        f"{WIND_HORIZONTAL_MAX_M_S:.0f} m/s the model supports")
    if abs(w[2]) > WIND_VERTICAL_MAX_M_S:
        raise WindError("wind.N", f"vertical mean wind {w[2]:.1f} m/s is outside +-{WIND_VERTICAL_MAX_M_S:.0f} "
                        "m/s (the Dryden low-altitude model has none)")
    if not (math.isfinite(gust_std_m_s) and 0.0 <= gust_std_m_s <= GUST_STD_MAX_M_S):
        raise WindError("wind.gust_std_m_s", f"{gust_std_m_s} m/s is outside [0, {GUST_STD_MAX_M_S:.0f}] m/s "
                        "(MIL-HDBK-1797 severe low-altitude turbulence)")
