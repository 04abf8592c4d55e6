"""The RTI's QP solvers on the same QP: HPIPM (interior point) and our Riccati PDAS agree,
the PDAS' partial Riccati restart changes nothing, and the IPOPT baseline says where its
time goes."""
import casadi as ca
import numpy as np
import pytest

from sitl.nmpc_rig import hover_reference
from flightstack.lib.nmpc import config as nmpc_config
from flightstack.lib.nmpc.controller import NmpcController
from flightstack.lib.rotation import euler_to_quat
from flightstack.model.m4 import NOMINAL
from flightstack.topics import VehicleState

EFF_LOST4 = np.array([1.0, 1.0, 1.0, 0.0])
QP_DATA = ("x0", "P", "dt", "Xref", "Uref", "Qw", "Rw", "lbu", "ubu", "lc", "uc", "Zc", "opt", "X", "U")
needs_hpipm = pytest.mark.skipif(not ca.has_conic("hpipm"), reason="this CasADi build has no hpipm plugin")


def state(roll=0.0, pitch=0.0, t_us=0):
    return VehicleState(t_us, t_us, np.array([0.0, 0.0, -5.0]), np.zeros(3), euler_to_quat(roll, pitch, 0.0),
                        np.zeros(3), phi=np.zeros(4), psi=np.zeros(4))


@pytest.fixture(scope="module")
def ctrl():
    """A saturated recovery QP: rotor 4 lost, rolled; three RTI ticks in (warm active sets)."""
    c = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"))
    for _ in range(3):
        c.step(0, state(roll=0.25, pitch=-0.1), hover_reference(), EFF_LOST4, True)
    return c


def _exact(qp):
    saved = qp.opt.copy()
    qp.opt[0] = qp.opt[6] = 50  # release soft penalties in every iteration: the exact QP solution
    qp.opt[3] = qp.opt[8] = 1e-9  # and no soft-limit hysteresis
    return saved


@needs_hpipm
def test_hpipm_and_pdas_solve_the_same_qp(ctrl):
    """HPIPM on a copy of the PDAS' QP data (same linearisation point, bounds, soft
    constraints, proximal terms) reaches the exact PDAS solution to its own tolerance."""
    from flightstack.lib.nmpc.hpipm_qp import HpipmRti

    qp = ctrl.solver.qp
    hp = HpipmRti(ctrl.ocp, ctrl.solver.key)
    for name in QP_DATA:
        getattr(hp, name)[...] = getattr(qp, name)
    assert hp.solve() == 0
    saved = _exact(qp)
    try:
        assert qp.solve() == 0
        info = qp.info_dict()
    finally:
        qp.opt[:] = saved
    L = ctrl.ocp.L
    assert info["n_active"] > 20  # thrust bounds and joint limits are in play
    assert np.abs(qp.U[:, L.T] - hp.U[:, L.T]).max() < 2e-3  # N
    assert np.abs(qp.X[:, :6] - hp.X[:, :6]).max() < 1e-4  # position, attitude
    assert np.abs(qp.X - hp.X).max() < 1e-3
    assert hp.info_dict()["cost"] == pytest.approx(info["cost"], rel=1e-5)
    assert hp.info_dict()["max_defect"] == info["max_defect"]  # the same linearisation point


@needs_hpipm
def test_hpipm_backend_plans_the_same_recovery():
    """Selected as the RTI's QP solver, HPIPM plans what PDAS plans: rotor 4 off, its
    opposite rotor on its bound, a cost within the PDAS' early-stop tolerance."""
    a = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"))
    b = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"), backend="hpipm")
    assert b.solver.backend in ("hpipm", "hpipm-vm")
    for _ in range(3):
        pa = a.step(0, state(roll=0.25, pitch=-0.1), hover_reference(), EFF_LOST4, True)
        pb = b.step(0, state(roll=0.25, pitch=-0.1), hover_reference(), EFF_LOST4, True)
    assert pb.status == 0 and pb.T[3] == 0.0
    assert np.abs(pa.T - pb.T).max() < 0.5  # N
    assert pb.cost == pytest.approx(pa.cost, rel=0.05)


def test_partial_riccati_restart_changes_nothing():
    """Restarting the backward pass at the latest changed stage gives the full passes'
    solution bit for bit, in the same number of iterations: every QP of a recovery that
    rolls through several states with time passing (warm active sets, as in flight)."""
    c = NmpcController(NOMINAL, nmpc_config.fault_tolerant("full"))
    qp = c.solver.qp
    partial_solve = qp.solve
    iterations = []

    def both() -> int:
        start = [getattr(qp, n).copy() for n in ("X", "U", "act_u", "act_c")]
        qp.opt[7] = 1.0
        try:
            full = (partial_solve(), qp.X.copy(), qp.U.copy(), qp.act_u.copy(), qp.info_dict()["iterations"])
        finally:
            qp.opt[7] = 0.0
        for n, v in zip(("X", "U", "act_u", "act_c"), start):
            getattr(qp, n)[...] = v
        status = partial_solve()
        it = qp.info_dict()["iterations"]
        assert (status, it) == (full[0], full[4])
        assert np.array_equal(qp.X, full[1]) and np.array_equal(qp.U, full[2])
        assert np.array_equal(qp.act_u, full[3])
        iterations.append(it)
        return status

    qp.solve = both
    for k, (roll, pitch) in enumerate([(0.0, 0.0), (0.3, -0.1), (0.2, 0.2), (-0.1, 0.3), (-0.3, 0.0), (0.1, -0.2)]):
        c.step(10000 * k, state(roll, pitch, t_us=10000 * k), hover_reference(), EFF_LOST4, True)
    assert max(iterations) > 2 and len(iterations) >= 6


def test_ipopt_baseline_reports_where_its_time_goes():
    """The thesis' IPOPT N = 5 at its optimum from a rolled hover: converged, and its CPU
    time split into the Hessian, the constraint Jacobian and the rest (bench figures)."""
    c = NmpcController(NOMINAL, nmpc_config.thesis_baseline("full"), solver="ipopt")
    plan = c.step(0, state(roll=0.2), hover_reference(), None, True)
    t = c.last_result.info["t_proc_s"]
    assert plan.status == 0 and c.last_result.iterations > 3
    assert t["hess_l"] > 0 and t["jac_g"] > 0
    assert t["hess_l"] + t["jac_g"] < t["total"]
    assert abs(plan.euler[-1, 0]) < 0.2  # the plan rolls back towards level
