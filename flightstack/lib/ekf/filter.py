"""Error-state inertial EKF core: nominal state + 16-state error covariance on filterpy.

Nominal state: p_N, v_N, q_NB, gyro bias b_g (body), accel bias b_a (body), baro offset b_h.
Error state (index):  0-2 dp, 3-5 dv, 6-8 dtheta (NED frame: q_true = exp(dtheta) * q),
9-11 db_g, 12-14 db_a, 15 db_h. The attitude error lives in the world frame so that a heading
error is the same vector over time, which makes delayed fusion from the state buffer exact
in attitude.

filterpy's `KalmanFilter` holds the error covariance (kf.P) and does every measurement update
(Joseph form) with kf.x as the error state: kf.x is zero before an update, the innovation is
passed as z, and the resulting kf.x is injected into the nominal state and zeroed again
(multiplicative quaternion reset, with the reset Jacobian applied to P). The IMU predict is
hand-written: the nominal propagation is non-linear and the covariance predict must be cheap.

Delayed measurements: every predicted nominal state is kept in a short ring buffer. A
measurement taken at t_s gets its innovation and Jacobian from the buffered state at t_s; the
correction is applied to the current state and to every buffered state newer than t_s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from flightstack.lib.rotation import quat_to_dcm, skew

N_STATES = 16
_NEVER = -(2 ** 62)
IP, IV, ITH, IBG, IBA, IBH = 0, 3, 6, 9, 12, 15
GRAVITY = 9.81


@dataclass(frozen=True)
class EkfNoise:
    """Filter tuning (PX4 ekf2 units: per-sample standard deviations at the IMU rate)."""

    gyro_noise: float = 0.015  # rad/s
    accel_noise: float = 0.35  # m/s^2
    gyro_bias_noise: float = 0.001  # rad/s^2
    accel_bias_noise: float = 0.003  # m/s^3
    baro_offset_noise: float = 0.08  # m/s (a 0.005 m/sqrt(s) walk at 250 Hz)
    gyro_bias_limit: float = 0.3  # rad/s
    accel_bias_limit: float = 0.4  # m/s^2
    # A clipped accelerometer axis lost an unknown part of its interval's velocity change:
    # it gets this much process noise for the sample (0.2 m/s at 250 Hz; a rigid 0.7 m/s
    # touchdown loses ~0.5 m/s in one sample past 16 g). Enough for the next GPS velocity to
    # be accepted, not so much that baro noise is read as velocity in the meantime.
    clip_accel_noise: float = 50.0  # m/s^2
    imu_dt_nominal: float = 0.004  # s


@dataclass
class FusionResult:
    accepted: bool
    test_ratio: float  # max over components of y_i^2 / (gate^2 S_ii); > 1 rejected
    innovation: np.ndarray


class InertialEkf:
    """The filter itself: predict with IMU samples, fuse measurements at their sample time."""

    BUFFER_LEN = 128  # 0.5 s at 250 Hz: covers GPS latency with margin

    def __init__(self, noise: EkfNoise = EkfNoise()):
        self.noise = noise
        self.kf = KalmanFilter(dim_x=N_STATES, dim_z=1)
        self._F = np.eye(N_STATES)
        self._I = np.eye(N_STATES)
        self._set_noise(noise)
        self.t_us = 0
        self.p = [0.0, 0.0, 0.0]
        self.v = [0.0, 0.0, 0.0]
        self.q = [1.0, 0.0, 0.0, 0.0]
        self.bg = [0.0, 0.0, 0.0]
        self.ba = [0.0, 0.0, 0.0]
        self.bh = 0.0
        self.w_B = [0.0, 0.0, 0.0]  # bias-corrected rate of the last sample
        self.a_N = [0.0, 0.0, 0.0]  # kinematic acceleration of the last sample
        self._buf = np.zeros((self.BUFFER_LEN, 11))  # ring of t_us, p, v, q
        self._buf_t = [_NEVER] * self.BUFFER_LEN  # the same times as a list: fast to scan
        self._head = 0
        self._n_predict = 0
        self.repairs = 0  # covariance repairs (should stay 0)

    # ---- set-up -----------------------------------------------------------------------------
    def _set_noise(self, n: EkfNoise) -> None:
        dt = n.imu_dt_nominal
        self._dt0 = dt
        q = np.zeros(N_STATES)
        q[IP:IP + 3] = 1e-12  # keeps P strictly positive definite
        q[IV:IV + 3] = (n.accel_noise * dt) ** 2
        q[ITH:ITH + 3] = (n.gyro_noise * dt) ** 2
        q[IBG:IBG + 3] = (n.gyro_bias_noise * dt) ** 2
        q[IBA:IBA + 3] = (n.accel_bias_noise * dt) ** 2
        q[IBH] = (n.baro_offset_noise * dt) ** 2
        self._Q0 = np.diag(q)
        self.kf.Q = self._Q0.copy()
        self._F[IP:IP + 3, IV:IV + 3] = np.eye(3) * dt
        self._F_dt = dt
        # flat indices of the time-varying blocks of F: dv/dtheta, dv/dba, dtheta/dbg
        r = np.arange(3)
        rows = np.repeat(r, 3)
        cols = np.tile(r, 3)
        self._idx_vth = (IV + rows) * N_STATES + ITH + cols
        self._idx_vba = (IV + rows) * N_STATES + IBA + cols
        self._idx_thbg = (ITH + rows) * N_STATES + IBG + cols
        self._idx_F = np.concatenate([self._idx_vth, self._idx_vba, self._idx_thbg])

    def set_noise(self, noise: EkfNoise) -> None:
        self.noise = noise
        self._set_noise(noise)

    def initialise(self, t_us: int, p, v, q, bg, ba, bh: float, P_diag: np.ndarray) -> None:
        self.t_us = int(t_us)
        self.p = [float(x) for x in p]
        self.v = [float(x) for x in v]
        qn = np.asarray(q, float) / np.linalg.norm(q)
        self.q = [float(x) for x in qn]
        self.bg = [float(x) for x in bg]
        self.ba = [float(x) for x in ba]
        self.bh = float(bh)
        self.kf.x = np.zeros((N_STATES, 1))
        self.kf.P = np.diag(np.asarray(P_diag, float))
        self._buf_t = [_NEVER] * self.BUFFER_LEN
        self._push()

    @property
    def P(self) -> np.ndarray:
        return self.kf.P

    # ---- prediction -------------------------------------------------------------------------
    def predict(self, t_us: int, accel_B, gyro_B, clipping: int = 0) -> None:
        """Propagate the nominal state and the error covariance to t_us with one IMU sample
        (clipping: the accelerometer axes that hit their range, x 1, y 2, z 4)."""
        dt = (t_us - self.t_us) * 1e-6
        self.t_us = t_us
        if dt <= 0.0:
            return
        if dt > 0.1:
            dt = 0.1  # a long IMU gap: hold the sample, do not integrate seconds of it
        bg, ba = self.bg, self.ba
        wx, wy, wz = gyro_B[0] - bg[0], gyro_B[1] - bg[1], gyro_B[2] - bg[2]
        ax, ay, az = accel_B[0] - ba[0], accel_B[1] - ba[1], accel_B[2] - ba[2]
        self.w_B = [wx, wy, wz]
        # q <- q * exp(w dt)
        rx, ry, rz = wx * dt, wy * dt, wz * dt
        ang = math.sqrt(rx * rx + ry * ry + rz * rz)
        if ang > 1e-9:
            s = math.sin(0.5 * ang) / ang
            dw, dx, dy, dz = math.cos(0.5 * ang), rx * s, ry * s, rz * s
        else:
            dw, dx, dy, dz = 1.0, 0.5 * rx, 0.5 * ry, 0.5 * rz
        qw, qx, qy, qz = self.q
        nw = qw * dw - qx * dx - qy * dy - qz * dz
        nx = qw * dx + qx * dw + qy * dz - qz * dy
        ny = qw * dy - qx * dz + qy * dw + qz * dx
        nz = qw * dz + qx * dy - qy * dx + qz * dw
        inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw * inv, nx * inv, ny * inv, nz * inv
        self.q = [qw, qx, qy, qz]
        # R_NB of the new attitude
        r00 = 1 - 2 * (qy * qy + qz * qz); r01 = 2 * (qx * qy - qw * qz); r02 = 2 * (qx * qz + qw * qy)
        r10 = 2 * (qx * qy + qw * qz); r11 = 1 - 2 * (qx * qx + qz * qz); r12 = 2 * (qy * qz - qw * qx)
        r20 = 2 * (qx * qz - qw * qy); r21 = 2 * (qy * qz + qw * qx); r22 = 1 - 2 * (qx * qx + qy * qy)
        # specific force rotated at mid-interval: R_mid a = R_new (a - 0.5 (w dt) x a)
        mx = ax - 0.5 * (ry * az - rz * ay)
        my = ay - 0.5 * (rz * ax - rx * az)
        mz = az - 0.5 * (rx * ay - ry * ax)
        fx = r00 * mx + r01 * my + r02 * mz
        fy = r10 * mx + r11 * my + r12 * mz
        fz = r20 * mx + r21 * my + r22 * mz
        anx, any_, anz = fx, fy, fz + GRAVITY
        self.a_N = [anx, any_, anz]
        p, v = self.p, self.v
        h = 0.5 * dt * dt
        self.p = [p[0] + v[0] * dt + anx * h, p[1] + v[1] * dt + any_ * h, p[2] + v[2] * dt + anz * h]
        self.v = [v[0] + anx * dt, v[1] + any_ * dt, v[2] + anz * dt]

        # error-state transition F = I + A dt (NED attitude error)
        F = self._F
        if dt != self._F_dt:
            F[0, 3] = F[1, 4] = F[2, 5] = dt
            self._F_dt = dt
        F.flat[self._idx_F] = (
            0.0, fz * dt, -fy * dt, -fz * dt, 0.0, fx * dt, fy * dt, -fx * dt, 0.0,  # -[f]x dt
            -r00 * dt, -r01 * dt, -r02 * dt, -r10 * dt, -r11 * dt, -r12 * dt, -r20 * dt, -r21 * dt, -r22 * dt,
            -r00 * dt, -r01 * dt, -r02 * dt, -r10 * dt, -r11 * dt, -r12 * dt, -r20 * dt, -r21 * dt, -r22 * dt,
        )
        kf = self.kf
        if dt == self._dt0:
            kf.P = F @ kf.P @ F.T + self._Q0
        else:
            kf.P = F @ kf.P @ F.T + self._Q0 * (dt / self._dt0) ** 2
        if clipping:
            R = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
            q = (self.noise.clip_accel_noise * dt) ** 2
            for i in range(3):
                if clipping >> i & 1:
                    c = np.array((R[0][i], R[1][i], R[2][i]))  # the body axis in NED
                    kf.P[IV:IV + 3, IV:IV + 3] += q * np.outer(c, c)
        self._n_predict += 1
        if self._n_predict % 50 == 0:
            self.condition()
            if self._n_predict % 250 == 0:
                self.check_positive_definite()
        self._push()

    def _push(self) -> None:
        h = self._head = (self._head + 1) % self.BUFFER_LEN
        self._buf_t[h] = self.t_us
        self._buf[h] = (self.t_us, *self.p, *self.v, *self.q)

    # ---- buffered states --------------------------------------------------------------------
    def _newest_at_or_before(self, t_us: int) -> int:
        """Ring index of the newest buffered state with time <= t_us, or -1."""
        tl, n, i = self._buf_t, self.BUFFER_LEN, self._head
        for _ in range(n):
            if tl[i] <= t_us:
                return i if tl[i] != _NEVER else -1
            i = i - 1 if i else n - 1
        return -1

    def state_at(self, t_us: int):
        """(p, v, q) of the nominal state at t_us, interpolated in the buffer; None if too old."""
        if t_us >= self.t_us:
            return np.array(self.p), np.array(self.v), np.array(self.q)
        i = self._newest_at_or_before(t_us)
        if i < 0:
            return None
        j = (i + 1) % self.BUFFER_LEN  # exists and is newer than t_us (i is not the head)
        r0, r1 = self._buf[i], self._buf[j]
        a = (t_us - r0[0]) / (r1[0] - r0[0])
        x = r0[1:11] + a * (r1[1:11] - r0[1:11])
        q = x[6:10]
        return x[0:3], x[3:6], q / math.sqrt(float(q @ q))

    # ---- measurement update -----------------------------------------------------------------
    def innovation_variance(self, H: np.ndarray, R: np.ndarray) -> np.ndarray:
        return H @ self.kf.P @ H.T + R

    def fuse(self, t_sample_us: int, y: np.ndarray, H: np.ndarray, R: np.ndarray,
             gate: float | None) -> FusionResult:
        """Gate and fuse innovation y = z - h(x(t_sample)) with Jacobian H (rows of 16),
        through filterpy's KalmanFilter.update (Joseph form). gate=None: gated by the caller."""
        ratio = 0.0
        if gate is not None:
            S = self.innovation_variance(H, R)
            ratio = float((y * y / (gate * gate * np.diag(S))).max())
            if not ratio <= 1.0:
                return FusionResult(False, ratio, y)
        kf = self.kf
        kf.x = np.zeros((N_STATES, 1))
        kf.update(y.reshape(-1, 1), R=R, H=H)
        self._inject(kf.x[:, 0], t_sample_us)
        kf.x[:] = 0.0
        return FusionResult(True, ratio, y)

    def fuse_scalar(self, t_sample_us: int, y: float, H: np.ndarray, r: float,
                    gate: float, frozen: slice | None = None) -> tuple[bool, float]:
        """One scalar measurement (H a dense row of 16): the same Joseph-form update as
        filterpy's KalmanFilter.update, written out for one row because filterpy spends
        ~25 us of bookkeeping on a 1x16 H. `frozen` states get no correction (a "consider"
        update: their uncertainty still counts in S, and Joseph form keeps P exact for the
        modified gain). Returns (accepted, test ratio)."""
        P = self.kf.P
        u = P @ H  # P H^T
        s = float(H @ u) + r  # H P H^T + R
        ratio = y * y / (gate * gate * s)
        if not ratio <= 1.0:
            return False, ratio
        K = u / s
        if frozen is not None:
            K[frozen] = 0.0
        A = self._I - K[:, None] * H[None, :]
        self.kf.P = A @ P @ A.T + r * (K[:, None] * K[None, :])  # (I-KH) P (I-KH)^T + K R K^T
        self._inject(K * y, t_sample_us)
        return True, ratio

    def _inject(self, dx: np.ndarray, t_sample_us: int) -> None:
        d = dx.tolist()
        if not math.isfinite(sum(d)):
            self.repairs += 1
            return
        p, v = self.p, self.v
        self.p = [p[0] + d[0], p[1] + d[1], p[2] + d[2]]
        self.v = [v[0] + d[3], v[1] + d[4], v[2] + d[5]]
        # q <- exp(dtheta) * q (NED-frame error)
        ex, ey, ez = 0.5 * d[6], 0.5 * d[7], 0.5 * d[8]
        ew = 1.0 / math.sqrt(1.0 + ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex * ew, ey * ew, ez * ew
        qw, qx, qy, qz = self.q
        nw = ew * qw - ex * qx - ey * qy - ez * qz
        nx = ew * qx + ex * qw + ey * qz - ez * qy
        ny = ew * qy - ex * qz + ey * qw + ez * qx
        nz = ew * qz + ex * qy - ey * qx + ez * qw
        inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        self.q = [nw * inv, nx * inv, ny * inv, nz * inv]
        lg, la = self.noise.gyro_bias_limit, self.noise.accel_bias_limit
        bg, ba = self.bg, self.ba
        self.bg = [min(lg, max(-lg, bg[i] + d[IBG + i])) for i in range(3)]
        self.ba = [min(la, max(-la, ba[i] + d[IBA + i])) for i in range(3)]
        self.bh += d[IBH]
        if t_sample_us >= self.t_us:
            self._buf[self._head] = (self.t_us, *self.p, *self.v, *self.q)
        else:  # the same correction for every buffered state since the measurement
            h = self._head
            i = self._newest_at_or_before(t_sample_us - 1)
            i = (h + 1) % self.BUFFER_LEN if i < 0 else i + 1  # first row at or after t_sample
            LT = _left_matrix((ew, ex, ey, ez)).T
            for seg in ((slice(i, h + 1),) if i <= h else (slice(i, None), slice(0, h + 1))):
                b = self._buf[seg]  # a view: corrected in place
                b[:, 1:7] += dx[IP:IV + 3]
                b[:, 7:11] = b[:, 7:11] @ LT  # unit dq: norms are kept
        if ex * ex + ey * ey + ez * ez > 2.5e-7:
            # reset Jacobian of the multiplicative attitude error: G = I + [dtheta/2]x; below
            # 1 mrad it changes P by < 1e-3 relative, so it is skipped (as ekf2 always does)
            G = np.eye(3) + skew((ex, ey, ez))
            P = self.kf.P
            P[ITH:ITH + 3, :] = G @ P[ITH:ITH + 3, :]
            P[:, ITH:ITH + 3] = P[:, ITH:ITH + 3] @ G.T

    # ---- resets -----------------------------------------------------------------------------
    def reset_position(self, p_N: np.ndarray, var: np.ndarray, idx=(0, 1, 2)) -> None:
        """Jump position components to a measurement; decorrelate them (PX4 resetHorizontalPosition)."""
        shift = np.zeros(3)
        for i in idx:  # (the buffer shifts with it: rows of never-set times are never read)
            shift[i] = float(p_N[i]) - self.p[i]
            self.p[i] = float(p_N[i])
        self._buf[:, 1:4] += shift
        self._reset_block([IP + i for i in idx], var)

    def reset_velocity(self, v_N: np.ndarray, var: np.ndarray) -> None:
        shift = np.asarray(v_N, float) - np.array(self.v)
        self.v = [float(x) for x in v_N]
        self._buf[:, 4:7] += shift
        self._reset_block([IV, IV + 1, IV + 2], var)

    def _reset_block(self, rows, var) -> None:
        P = self.kf.P
        P[rows, :] = 0.0
        P[:, rows] = 0.0
        P[rows, rows] = var
        self.kf.P = P

    # ---- numerical hygiene ------------------------------------------------------------------
    VAR_MAX = np.array([1e6] * 3 + [1e4] * 3 + [1.0] * 3 + [0.1] * 3 + [1.0] * 3 + [1e4])
    VAR_MIN = np.array([1e-10] * 3 + [1e-10] * 3 + [1e-12] * 3 + [1e-14] * 3 + [1e-12] * 3 + [1e-10])

    def condition(self) -> None:
        """Symmetrise, bound the variances, and repair P if it ever stops being finite PD."""
        P = self.kf.P
        P = 0.5 * (P + P.T)
        d = np.diag(P)
        if not np.all(np.isfinite(P)) or np.any(d <= 0.0):
            self.repairs += 1
            P = np.diag(np.clip(np.where(np.isfinite(d) & (d > 0), d, self.VAR_MAX), self.VAR_MIN, self.VAR_MAX))
        elif np.any(d > self.VAR_MAX) or np.any(d < self.VAR_MIN):
            # scale rows/cols so the variance sits on its bound, keeping correlations
            s = np.sqrt(np.clip(d, self.VAR_MIN, self.VAR_MAX) / d)
            P = P * s[:, None] * s[None, :]
        self.kf.P = P

    def check_positive_definite(self) -> bool:
        """Cholesky test (a few microseconds); repairs P with a diagonal reset if it fails."""
        try:
            np.linalg.cholesky(self.kf.P)
            return True
        except np.linalg.LinAlgError:
            self.repairs += 1
            d = np.clip(np.abs(np.diag(self.kf.P)), self.VAR_MIN, self.VAR_MAX)
            self.kf.P = np.diag(d)
            return False

    def nominal_finite(self) -> bool:
        return all(math.isfinite(x) for x in (*self.p, *self.v, *self.q, *self.bg, *self.ba, self.bh))

    def R_NB(self) -> np.ndarray:
        return quat_to_dcm(np.array(self.q))


def _left_matrix(a: np.ndarray) -> np.ndarray:
    """L(a) with a * b = L(a) @ b (w-first quaternions)."""
    w, x, y, z = a
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])
