"""The NMPC core: the RTI converges to the NLP optimum IPOPT finds, the OSQP and native QP
solvers agree, bad input never reaches the solver, failures hold the shifted plan."""
import os

import numpy as np
import pytest

from sitl.nmpc_rig import hover_reference
from flightstack.lib.nmpc import codegen
from flightstack.lib.nmpc import config as nmpc_config
from flightstack.lib.nmpc.controller import NmpcController, sample_reference
from flightstack.lib.nmpc.rti import RtiSolver
from flightstack.lib.rotation import euler_to_quat
from flightstack.model.m4 import NOMINAL
from flightstack.topics import NmpcPlan, ReferenceTrajectory, VehicleState

EFF_LOST4 = np.array([1.0, 1.0, 1.0, 0.0])


def state(roll=0.0, pitch=0.0, yaw=0.0, p=(0.0, 0.0, -5.0), phi=None, psi=None, t_us=0):
    return VehicleState(t_us, t_us, np.array(p, dtype=float), np.zeros(3), euler_to_quat(roll, pitch, yaw),
                        np.zeros(3), phi=np.zeros(4) if phi is None else np.asarray(phi, float),
                        psi=np.zeros(4) if psi is None else np.asarray(psi, float))


@pytest.fixture(scope="module")
def ctrl():
    return NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"))


def converge(c, st, eff, ticks):
    """Same state every tick, no time passing: the RTI iterates towards a fixed point."""
    c.reset()
    for _ in range(ticks):
        plan = c.step(0, st, hover_reference(), eff, True)
    return plan


def test_pdas_qp_solution_matches_osqp(ctrl):
    """One RTI QP (rotor 4 lost, thrust and joint-limit constraints active): the Riccati
    active-set solver, run to convergence, gives OSQP's high-accuracy solution."""
    from flightstack.lib.nmpc.osqp_qp import OsqpRti

    st = state(roll=0.25, pitch=-0.1)
    converge(ctrl, st, EFF_LOST4, 5)
    qp = ctrl.solver.qp
    X0, U0 = qp.X.copy(), qp.U.copy()
    ref = OsqpRti(ctrl.ocp, ctrl.solver.key,
                  settings=dict(eps_abs=1e-8, eps_rel=1e-8, max_iter=200000, polishing=True,
                                polish_refine_iter=10))
    for name in ("x0", "P", "dt", "Xref", "Uref", "Qw", "Rw", "lbu", "ubu", "lc", "uc", "Zc"):
        getattr(ref, name)[...] = getattr(qp, name)
    ref.X[:], ref.U[:] = X0, U0
    assert ref.solve() == 0
    saved = qp.opt.copy()
    try:
        qp.opt[0], qp.opt[4], qp.opt[5], qp.opt[6] = 50, 0.0, 0.0, 50  # exact: no damping
        qp.opt[3] = qp.opt[8] = 1e-9  # and no soft-limit hysteresis
        assert qp.solve() == 0
        info = qp.info_dict()
    finally:
        qp.opt[:] = saved
    assert info["n_active"] > 20 and info["iterations"] > 1
    L = ctrl.ocp.L
    assert np.abs(qp.U[:, L.T] - ref.U[:, L.T]).max() < 1e-3  # N
    assert np.abs(qp.U[:, 4:] - ref.U[:, 4:]).max() < 0.1  # rad/s^2 (weakly penalised)
    assert np.abs(qp.X[:, :6] - ref.X[:, :6]).max() < 1e-4  # position, attitude
    assert np.abs(qp.X - ref.X).max() < 5e-3  # joint rates follow the joint accelerations
    assert info["cost"] == pytest.approx(ref.info_dict()["cost"], rel=1e-6)
    ctrl.reset()


def test_rti_converges_to_an_nlp_optimum(ctrl):
    """Iterated on one state, the Gauss-Newton RTI reaches a feasible stationary point of the
    NLP: IPOPT (exact Hessian) started there barely moves. (Postures make the problem
    non-convex and flat, so a cold IPOPT may settle in another optimum.)"""
    st = state(roll=0.2, pitch=-0.1)
    plan = converge(ctrl, st, None, 150)
    res = ctrl.last_result
    assert res.info["max_defect"] < 1e-6  # the dynamics hold
    ip = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"), solver="ipopt")
    ip.solver.warm_start(res.X, res.U)
    ref = ip.step(0, st, hover_reference(), None, True)
    assert ref.status == 0 and plan.status == 0
    assert plan.cost == pytest.approx(ref.cost, rel=0.01)
    assert np.abs(plan.T - ref.T).max() < 0.5  # N
    assert np.abs(plan.euler - ref.euler).max() < 0.01  # rad, predicted attitude


def test_osqp_backend_agrees_with_native(ctrl):
    """The OSQP backend (RTI tolerance 1e-3; exactness is checked above) plans the same
    recovery: the same saturations, a similar cost."""
    st = state(roll=0.25, pitch=-0.1)
    plan = converge(ctrl, st, EFF_LOST4, 3)
    oq = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"), backend="osqp")
    assert oq.solver.backend in ("osqp", "osqp-vm")
    p2 = converge(oq, st, EFF_LOST4, 3)
    assert p2.status in (0, 1)
    assert p2.T[0] == pytest.approx(30.0, abs=0.05) and p2.T[3] == 0.0 and plan.T[0] == pytest.approx(30.0)
    assert p2.cost == pytest.approx(plan.cost, rel=0.2)


def test_limits_hold_from_a_state_outside_the_constraints(ctrl):
    """Rolled past 90 deg with joints beyond their stops: the soft constraints keep the QP
    feasible, nothing raises, and the inputs are inside their hard limits."""
    ctrl.reset()
    st = state(roll=1.8, pitch=0.3, phi=[-0.1, 1.7, 0.2, 0.0], psi=[1.7, -0.1, 0.0, 0.3])
    lim = ctrl.cfg.limits
    for k in range(5):
        plan = ctrl.step(k * 10000, st, hover_reference(), EFF_LOST4, True)
        assert plan.status in (0, 1)
        assert np.all(plan.T >= 0) and np.all(plan.T <= lim.thrust_max_N)
        assert plan.T[3] == 0.0
        assert np.all(np.abs(plan.phi_acc) <= lim.joint_acc_max_rad_s2)
        assert np.all(np.abs(plan.psi_acc) <= lim.joint_acc_max_rad_s2)


def test_non_finite_state_or_reference_holds_the_plan(ctrl):
    ctrl.reset()
    good = ctrl.step(0, state(), hover_reference(), None, True)
    X_before = ctrl.solver.X.copy()
    bad_state = state(t_us=10000)
    bad_state.p_N[0] = np.nan
    p1 = ctrl.step(10000, bad_state, hover_reference(), None, True)
    assert p1.status == 3
    assert np.array_equal(ctrl.solver.X, X_before)  # never reached the solver
    assert np.allclose(p1.T, good.T_plan[0])  # held (10 ms into its first interval)
    bad_ref = ReferenceTrajectory(0, np.array([0]), np.array([[0.0, np.inf, -5.0]]), np.zeros((1, 3)), np.zeros(1))
    p2 = ctrl.step(20000, state(t_us=20000), bad_ref, None, True)
    assert p2.status == 3
    assert np.array_equal(ctrl.solver.X, X_before)
    # a held plan advances along its own time axis
    p3 = ctrl.step(60000, None, hover_reference(), None, True)
    assert p3.status == 3 and np.allclose(p3.T, good.T_plan[1])
    assert ctrl.bad_input_count == 3
    # and the next good tick solves again
    assert ctrl.step(70000, state(t_us=70000), hover_reference(), None, True).status in (0, 1)


def test_disarmed_outputs_zero_and_drops_the_warm_start(ctrl):
    ctrl.step(0, state(), hover_reference(), None, True)
    assert ctrl.solver._warm
    plan = ctrl.step(10000, state(t_us=10000), hover_reference(), None, False)
    assert np.all(plan.T == 0) and np.all(plan.phi_acc == 0) and np.all(plan.psi_acc == 0)
    assert not ctrl.solver._warm


def test_late_solve_holds_the_previous_plan_and_counts():
    cfg = nmpc_config.fault_tolerant("full")
    c = NmpcController(NOMINAL, cfg)
    first = c.step(0, state(), hover_reference(), None, True)
    c.cfg = cfg.with_(deadline_us=1)  # every solve is now "late"
    p = c.step(10000, state(roll=0.2, t_us=10000), hover_reference(), None, True)
    assert p.status == 2 and p.failed_count == 1 and c.failed_count == 1
    assert np.allclose(p.T, first.T_plan[0])


def test_reference_sampling_and_hold():
    ref = ReferenceTrajectory(0, np.array([0, 1_000_000]), np.array([[0.0, 0, -5], [1.0, 2, -6]]),
                              np.array([[1.0, 2, -1], [1.0, 2, -1]]), np.array([3.0, -3.0]))
    h = sample_reference(ref, np.array([0, 250_000, 2_000_000]))
    assert np.allclose(h.p_N[1], [0.25, 0.5, -5.25])
    assert np.allclose(h.p_N[2], [1.0, 2, -6])  # held beyond the end
    # yaw 3 -> -3 rad is a 0.28 rad turn through pi, not 6 rad the long way
    assert abs(h.yaw[1] - (3.0 + 0.25 * (2 * np.pi - 6.0))) < 1e-9
    c = NmpcController(NOMINAL, nmpc_config.fault_tolerant("sagittal"))
    c.step(0, state(p=(1.0, 2.0, -4.0)), None, None, True)
    Xr = c.solver._impl.Xref
    c.step(10000, state(p=(1.5, 2.0, -4.0), t_us=10000), None, None, True)
    assert np.allclose(c.solver._impl.Xref[:, :3], [1.0, 2.0, -4.0])  # latched, not chasing
    assert np.allclose(Xr[:, :3], c.solver._impl.Xref[:, :3])


def test_compiled_code_is_cached_and_vm_fallback(monkeypatch, tmp_path):
    ocp_ctrl = NmpcController(NOMINAL, nmpc_config.fault_tolerant("sagittal"))
    lib = ocp_ctrl.solver._impl.lib_path
    assert lib.exists() and lib.parent == codegen.cache_dir()
    mtime = os.path.getmtime(lib)
    again = RtiSolver(ocp_ctrl.ocp)
    assert again._impl.lib_path == lib and os.path.getmtime(lib) == mtime
    # no compiler: OSQP with the derivatives in CasADi's VM, a comparable answer (OSQP runs to
    # the loose RTI tolerance)
    monkeypatch.setenv("CC", "")
    monkeypatch.setenv("M4_CACHE_DIR", str(tmp_path))
    vm = NmpcController(NOMINAL, nmpc_config.fault_tolerant("sagittal"))
    assert vm.solver.backend == "osqp-vm"
    st = state(roll=0.1)
    a = vm.step(0, st, hover_reference(), None, True)
    b = ocp_ctrl.step(0, st, hover_reference(), None, True)
    assert isinstance(a, NmpcPlan) and a.status in (0, 1)
    assert np.abs(a.T - b.T).max() < 2.0 and a.cost < 1.5 * b.cost
    assert np.all(a.T >= 0) and np.all(a.T <= vm.cfg.limits.thrust_max_N)
    assert not list(tmp_path.glob("*.so"))
