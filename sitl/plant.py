"""The M4 plant: pybullet rigid-body physics plus rotor, joint-servo and fault models.

Per step (1 kHz default): rotor thrust follows the command through a first-order lag
(model.motor_time_constant_s) toward clip(T_cmd, 0, thrust_max), times the per-rotor
effectiveness (1 - loss); each rotor link gets its thrust along its axis, at its origin.
The reaction moments SPIN_i k T_i n_i are pure couples, so they are summed with the body
damping -gamma w into one torque on the base (identical motion: the servo-held legs pass a
couple on unchanged; it saves four pybullet calls per step). Optional drag -c|v - wind|(v -
wind) acts on the base; with drag_coeff = 0 wind has no effect. All forces and torques go
in WORLD_FRAME, computed here (pybullet's LINK_FRAME torque on multibodies has been wrong in
past releases, and LINK_FRAME forces use link transforms that are one step stale). Joints track a reference obtained by
integrating the commanded accelerations, clamped to the joint range (and, in "sagittal"
mode, to phi_front + phi_rear <= sagittal_pair_max_rad per side), through pybullet
POSITION_CONTROL motors limited to joint_torque_max_Nm.

Reference point: p_N / v_N / a_N are those of the base link origin, the hip-plane centre,
NOT the centre of mass, which moves with the legs. Ground plane z_N = 0. Friction: one
Coulomb coefficient, 0.6, between the thesis' 0.7 static and 0.5 dynamic (GROUND_FRICTION).
"""
from __future__ import annotations

import ctypes
import math
import os
import sys
import tempfile

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from flightstack.model.m4 import LEG_FORE, LEG_SIDE, N_ROTORS, NOMINAL, SPIN, M4Model
from flightstack.topics import GroundTruth
from sitl import frames
from sitl.topic_build import frozen_builder
from sitl.urdf import ARTICULATIONS, write_urdf

GROUND_FRICTION = 0.6
# POSITION_CONTROL gains in pybullet's normalised units: the joint velocity the motor aims
# for over a step is target velocity + kp * position error / dt + kd * velocity error
# (torque-limited); kp 0.5 halves a tracking error per step.
JOINT_KP = 0.5
JOINT_KD = 1.0

_new_truth = frozen_builder(GroundTruth)  # built every step: skips the 13-field __init__

# Rotor links have their inertial frame at the link origin, so getLinkState's COM pose
# (entries 0, 1; double precision, unlike entries 4, 5) is the rotor pose.
# Sagittal pairs on one side: (front leg index, rear leg index).
SIDE_PAIRS = tuple(
    (next(i for i in range(N_ROTORS) if LEG_SIDE[i] == s and LEG_FORE[i] > 0),
     next(i for i in range(N_ROTORS) if LEG_SIDE[i] == s and LEG_FORE[i] < 0))
    for s in (-1, +1))


def _floats(x):  # Python floats compare and convert ~5x faster than numpy scalars (250 Hz inputs)
    return x.tolist() if isinstance(x, np.ndarray) else x


def _connect_quietly() -> bullet_client.BulletClient:
    """A DIRECT client without pybullet's "argv[0]=" line on stdout (it would corrupt the
    CLI's JSON output)."""
    sys.stdout.flush()
    saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
    return client


class Plant:
    def __init__(self, model: M4Model = NOMINAL, articulation: str = "full", dt_s: float = 0.001,
                 drag_coeff: float = 0.0, wind_N: np.ndarray | None = None, urdf_dir: str | None = None):
        if articulation not in ARTICULATIONS:
            raise ValueError(f"articulation must be one of {ARTICULATIONS}, got {articulation!r}")
        self.model = model
        self.articulation = articulation
        self.full = articulation == "full"
        self.dt_s = float(dt_s)
        self.dt_us = int(round(dt_s * 1e6))
        self.drag_coeff = float(drag_coeff)
        self.aero = None  # sitl.aero.Aerodynamics: drag, turbulence, ground effect, battery limit
        self._wind_W = (0.0, 0.0, 0.0)
        if wind_N is not None:
            self.set_wind(wind_N)

        self._own_dir = None
        if urdf_dir is None:
            self._own_dir = tempfile.TemporaryDirectory(prefix="m4_urdf_")
            urdf_dir = self._own_dir.name
        os.makedirs(urdf_dir, exist_ok=True)
        self.urdf_path = write_urdf(model, articulation, os.path.join(urdf_dir, f"m4_{articulation}.urdf"))

        p = _connect_quietly()
        self._p = p
        # The per-step path calls pybullet directly with the client id: BulletClient's
        # attribute wrapper costs ~2 us per call.
        self._cid = p._client
        p.setGravity(0, 0, -model.g)
        p.setTimeStep(self.dt_s)
        p.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1)
        plane_shape = p.createCollisionShape(pybullet.GEOM_PLANE)
        self.plane = p.createMultiBody(0, plane_shape)
        flags = (pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_USE_SELF_COLLISION
                 | pybullet.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS)
        self.robot = p.loadURDF(self.urdf_path, [0, 0, 1], flags=flags)

        names = {}
        for j in range(p.getNumJoints(self.robot)):
            info = p.getJointInfo(self.robot, j)
            names[info[1].decode()] = j  # joint j's child link has index j
        self.sag_idx = [names[f"sag_{i}"] for i in range(N_ROTORS)]
        self.front_idx = [names[f"front_{i}"] for i in range(N_ROTORS)]
        self.rotor_idx = list(self.front_idx)  # child link of front_i is rotor_i
        self.joint_idx = self.sag_idx + (self.front_idx if self.full else [])
        self._nj = len(self.joint_idx)

        # No default damping (we model gamma ourselves), one friction coefficient.
        p.changeDynamics(self.plane, -1, lateralFriction=1.0)
        for link in [-1] + list(range(p.getNumJoints(self.robot))):
            p.changeDynamics(self.robot, link, linearDamping=0.0, angularDamping=0.0,
                             lateralFriction=GROUND_FRICTION, jointDamping=0.0)

        lim = model.limits
        self._jmin, self._jmax = lim.joint_min_rad, lim.joint_max_rad
        self._pair_max = lim.sagittal_pair_max_rad
        self._acc_max = lim.joint_acc_max_rad_s2
        self._tmax = lim.thrust_max_N
        self._alpha = 1.0 - math.exp(-self.dt_s / model.motor_time_constant_s)
        self._kT = [SPIN[i] * model.k_moment for i in range(N_ROTORS)]
        self._gamma = model.gamma_damping
        self._forces = [model.joint_torque_max_Nm] * self._nj
        self._kp = [JOINT_KP] * self._nj
        self._kd = [JOINT_KD] * self._nj
        # Highest point of any collision shape above the base origin: contacts are only
        # possible (and looked up) below it.
        reach_rotor = math.hypot(model.hip_x_m, model.hip_y_m) + model.leg_length_m + \
            model.rotor_radius_m + model.rotor_thickness_m
        self._contact_height = max(reach_rotor, 0.5 * math.hypot(*model.body_size_m)) + 0.05
        self._zeros_psi = [] if self.full else [0.0] * 4
        self.reset()

    # ---- set-up -------------------------------------------------------------------------
    def reset(self, p_N=(0, 0, 0), q_NB=(1, 0, 0, 0), phi=None, psi=None, v_N=(0, 0, 0), w_B=(0, 0, 0),
              on_ground=True, T_N=None):
        """Place the robot. on_ground=True rests it on the ground plane at p_N's x, y (p_N's z
        is ignored). T_N: initial actual rotor thrusts (default 0, i.e. motors at rest)."""
        p = self._p
        phi = [0.0] * 4 if phi is None else [float(x) for x in phi]
        psi = [0.0] * 4 if psi is None or not self.full else [float(x) for x in psi]
        self._ref = [min(max(x, self._jmin), self._jmax) for x in phi + psi]
        if not self.full:
            self._enforce_pairs(self._ref, [0.0] * 8)
        self._ref_rate = [0.0] * 8
        self._ref_start = list(self._ref)
        self._acc = [0.0] * 8
        q_W = frames.quat_nb_to_wb_xyzw(q_NB)
        pos_W = tuple(frames.vec_n_to_w(p_N))
        p.resetBasePositionAndOrientation(self.robot, pos_W, q_W)
        for k, j in enumerate(self.joint_idx):
            p.resetJointState(self.robot, j, self._ref[k], 0.0)
        if on_ground:
            pos_W = (pos_W[0], pos_W[1], pos_W[2] - self._lowest_point_W() + 1e-4)
            p.resetBasePositionAndOrientation(self.robot, pos_W, q_W)
        v_W = tuple(frames.vec_n_to_w(v_N))
        w_W = frames.rotate_t_xyzw(q_W, tuple(frames.vec_frd_to_flu(w_B)))
        p.resetBaseVelocity(self.robot, v_W, w_W)
        self._T_cmd = [0.0] * 4
        self._T = [0.0] * 4 if T_N is None else [min(max(float(t), 0.0), self._tmax) for t in T_N]
        self._eff = [1.0] * 4
        self._v_prev_W = v_W
        self._steps = 0
        self._truth_cache = None
        self._state_cache = None
        self._send_joint_targets()

    def _lowest_point_W(self) -> float:
        """Exact lowest world z of the collision shapes (base box corners, rotor discs)."""
        p = self._p
        pos, q = p.getBasePositionAndOrientation(self.robot)
        a, b, c = self.model.body_size_m
        zmin = min(pos[2] + frames.rotate_t_xyzw(q, (sx * a / 2, sy * b / 2, sz * c / 2))[2]
                   for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1))
        R, h = self.model.rotor_radius_m, self.model.rotor_thickness_m / 2
        for st in p.getLinkStates(self.robot, self.rotor_idx, computeForwardKinematics=1):
            az = frames.z_axis_xyzw(st[1])[2]
            zc = st[0][2] - R * math.sqrt(max(0.0, 1.0 - az * az)) - h * abs(az)
            zmin = min(zmin, zc)
        return zmin

    # ---- inputs -------------------------------------------------------------------------
    def set_motor_thrusts(self, T_cmd_N) -> None:
        """Commanded thrust per rotor, N; NaN = stopped."""
        tmax = self._tmax
        self._T_cmd = [0.0 if t != t else (0.0 if t < 0.0 else (tmax if t > tmax else float(t)))
                       for t in _floats(T_cmd_N)]

    def set_joint_accelerations(self, phi_acc, psi_acc=None) -> None:
        """Joint reference accelerations, rad/s^2, held until changed (NaN -> 0)."""
        acc = [float(a) if a == a else 0.0 for a in _floats(phi_acc)]
        if self.full and psi_acc is not None:
            acc += [float(a) if a == a else 0.0 for a in _floats(psi_acc)]
        else:
            acc += [0.0] * 4
        self._acc = acc

    def set_effectiveness(self, eff) -> None:
        """Rotor effectiveness 0..1 (1 - loss of effectiveness), applied from the next step."""
        self._eff = [min(max(float(e), 0.0), 1.0) for e in eff]

    def set_wind(self, wind_N) -> None:
        self._wind_W = tuple(float(x) for x in frames.vec_n_to_w(wind_N))

    # ---- stepping -----------------------------------------------------------------------
    def _enforce_pairs(self, ref, rate) -> None:
        jmin, pmax, two_a = self._jmin, self._pair_max, 4.0 * self._acc_max
        for f, r in SIDE_PAIRS:
            room = pmax - ref[f] - ref[r]
            s = rate[f] + rate[r]
            if room <= 0.0:
                # Back both legs off equally; a leg at its lower stop leaves it to the other.
                df = min(-room / 2, ref[f] - jmin)
                ref[f] -= df
                ref[r] = max(jmin, ref[r] + room + df)
                if s > 0.0:
                    rate[f] -= s / 2
                    rate[r] -= s / 2
            elif s > 0.0 and s * s > two_a * room:
                # Brake the pair so the sum arrives at the limit with zero rate.
                cut = (s - math.sqrt(two_a * room)) / 2
                rate[f] -= cut
                rate[r] -= cut

    def _integrate_joints(self) -> None:
        """Reference = integral of the commanded accelerations, kept inside the joint range.

        Like a servo's soft limits, the reference brakes at joint_acc_max before a stop so
        it reaches the stop at rest instead of slamming into it (the plant's joints then
        never overshoot by more than the tracking error)."""
        dt, jmin, jmax, two_a = self.dt_s, self._jmin, self._jmax, 2.0 * self._acc_max
        ref, rate, acc = self._ref, self._ref_rate, self._acc
        n = 8 if self.full else 4
        if not any(acc) and not any(rate):
            return False  # at rest: nothing to integrate
        for k in range(n):
            x = ref[k]
            w = rate[k] + acc[k] * dt
            if w > 0.0:
                d = jmax - x
                if w * w > two_a * d:
                    w = math.sqrt(two_a * d) if d > 0.0 else 0.0
            elif w < 0.0:
                d = x - jmin
                if w * w > two_a * d:
                    w = -math.sqrt(two_a * d) if d > 0.0 else 0.0
            x += w * dt
            if x <= jmin:
                x = jmin
                if w < 0.0:
                    w = 0.0
            elif x >= jmax:
                x = jmax
                if w > 0.0:
                    w = 0.0
            ref[k] = x
            rate[k] = w
        if not self.full:
            self._enforce_pairs(ref, rate)
        return True

    def _send_joint_targets(self) -> None:
        n = self._nj  # positional: (body, joints, mode, positions, velocities, forces, kp, kd, client)
        pybullet.setJointMotorControlArray(
            self.robot, self.joint_idx, pybullet.POSITION_CONTROL, self._ref_start[:n],
            self._ref_rate[:n], self._forces, self._kp, self._kd, self._cid)
        # pybullet keeps motor targets: at rest they need not be sent again.
        self._targets_static = not any(self._ref_rate)

    def step(self) -> None:
        pb, cid, robot = pybullet, self._cid, self.robot
        alpha, eff, T, Tc, kT = self._alpha, self._eff, self._T, self._T_cmd, self._kT
        WORLD, ridx, z_axis = pybullet.WORLD_FRAME, self.rotor_idx, frames.z_axis_xyzw
        # All arguments positional (pybullet's keyword parsing costs 0.5-2 us a call). Link
        # states: (body, links, computeLinkVelocity, computeForwardKinematics, client).
        states = pb.getLinkStates(robot, ridx, 0, 0, cid)
        if self._state_cache is None:
            self._state_cache = (pb.getBasePositionAndOrientation(robot, cid)
                                 + pb.getBaseVelocity(robot, cid))
        pos, _, v, w = self._state_cache
        g = -self._gamma
        # The rotors' reaction moments are pure couples: on the servo-held legs they reach
        # the base unchanged, so they go into the one base torque with the damping.
        mx, my, mz = g * w[0], g * w[1], g * w[2]
        if self.aero is not None:
            self.aero.apply(self, states, pos, self._state_cache[1], v)
        for i in range(N_ROTORS):
            T[i] += alpha * (Tc[i] - T[i])
            Ti = T[i] * eff[i]
            if Ti > 0.0:
                st = states[i]
                nx, ny, nz = z_axis(st[1])
                pb.applyExternalForce(robot, ridx[i], (Ti * nx, Ti * ny, Ti * nz), st[0], WORLD, cid)
                m = kT[i] * Ti
                mx += m * nx
                my += m * ny
                mz += m * nz
        pb.applyExternalTorque(robot, -1, (mx, my, mz), WORLD, cid)
        if self.drag_coeff > 0.0:
            wx, wy, wz = self._wind_W
            rx, ry, rz = v[0] - wx, v[1] - wy, v[2] - wz
            c = -self.drag_coeff * math.sqrt(rx * rx + ry * ry + rz * rz)
            pb.applyExternalForce(robot, -1, (c * rx, c * ry, c * rz), pos, WORLD, cid)
        # pybullet's motor reaches p_target + v_target*dt at the end of the step, so the
        # position target is the reference at the start of the step.
        self._ref_start[:] = self._ref
        if self._integrate_joints() or not self._targets_static:
            self._send_joint_targets()
        pb.stepSimulation(cid)
        self._v_prev_W = v
        self._steps += 1
        self._truth_cache = None
        self._state_cache = None

    @property
    def time_us(self) -> int:
        return self._steps * self.dt_us

    # ---- outputs ------------------------------------------------------------------------
    def truth(self) -> GroundTruth:
        """Ground truth at time_us (cached until the next step)."""
        if self._truth_cache is not None:
            return self._truth_cache
        pb, cid, robot = pybullet, self._cid, self.robot
        pos, q_W = pb.getBasePositionAndOrientation(robot, cid)
        v, w = pb.getBaseVelocity(robot, cid)
        self._state_cache = (pos, q_W, v, w)
        inv_dt = 1.0 / self.dt_s
        vp = self._v_prev_W
        js = pb.getJointStates(robot, self.joint_idx, cid)
        T, eff = self._T, self._eff
        # One float list -> one array, sliced into the fields (each += extends in place).
        x = frames.base_state_w_to_n(pos, q_W, v, w)
        x += ((v[0] - vp[0]) * inv_dt, -((v[1] - vp[1]) * inv_dt), -((v[2] - vp[2]) * inv_dt))  # a_N
        x += [s[0] for s in js] + self._zeros_psi
        x += [s[1] for s in js] + self._zeros_psi
        x += [T[0] * eff[0], T[1] * eff[1], T[2] * eff[2], T[3] * eff[3]] + eff
        a = np.array(x)
        self._truth_cache = _new_truth((
            self._steps * self.dt_us, a[0:3], a[3:6], a[6:10], a[10:13], a[13:16],
            a[16:20], a[20:24], a[24:28], a[28:32], a[32:36], a[36:40],
            pos[2] < self._contact_height and self.in_contact()))
        return self._truth_cache

    def in_contact(self) -> bool:
        return len(pybullet.getContactPoints(self.robot, self.plane, -2, -2, self._cid)) > 0  # -2: any link

    def joint_reference(self) -> tuple[np.ndarray, np.ndarray]:
        """The servo reference (angles [8] = phi then psi, rates [8])."""
        return np.array(self._ref), np.array(self._ref_rate)

    def rotor_poses_N(self) -> tuple[np.ndarray, np.ndarray]:
        """World NED positions [4, 3] and thrust axes [4, 3] of the rotor links (tests)."""
        st = self._p.getLinkStates(self.robot, self.rotor_idx, computeForwardKinematics=1)
        r = np.array([frames.vec_w_to_n(s[0]) for s in st])
        n = np.array([frames.vec_w_to_n(frames.z_axis_xyzw(s[1])) for s in st])
        return r, n

    @property
    def client(self):
        """The pybullet client (for tests and the bench only)."""
        return self._p

    def close(self) -> None:
        if self._p is not None:
            try:
                self._p.disconnect()
            except pybullet.error:
                pass
            self._p = None
        if self._own_dir is not None:
            self._own_dir.cleanup()
            self._own_dir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
