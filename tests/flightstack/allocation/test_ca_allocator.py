"""OSQP control allocation: exactness on feasible demands, priorities, bounds, fallback."""
import math

import numpy as np

from flightstack.lib.allocation.allocator import AllocatorConfig, ControlAllocator
from flightstack.lib.allocation.effectiveness import shift_moments
from flightstack.lib.allocation.mass_properties import mass_properties
from flightstack.model.m4 import AGILE, NOMINAL, effectiveness_matrix

MD = NOMINAL
T_MAX = MD.limits.thrust_max_N
B_NOM = effectiveness_matrix(MD, np.zeros(4), np.zeros(4))
HOVER = np.array([0, 0, 0, 0, 0, -MD.weight_N])


def _random_posture(rng):
    phi, psi = rng.uniform(0.0, 1.2, 4), rng.uniform(0.0, 1.0, 4)
    c = mass_properties(MD, phi, psi).com_B
    return shift_moments(effectiveness_matrix(MD, phi, psi), c)


def test_10000_random_feasible_demands_are_met_exactly():
    rng = np.random.default_rng(0)
    alloc = ControlAllocator()
    worst = 0.0
    for k in range(10_000):
        if k % 4 == 0:
            B = _random_posture(rng)
        # Random effectiveness bounds on some rotors; a demand some thrust vector inside them makes.
        eta = np.where(rng.random(4) < 0.3, rng.uniform(0.2, 1.0, 4), 1.0)
        t_max = eta * T_MAX
        wrench = B @ (rng.uniform(0, 1, 4) * t_max)
        a = alloc.allocate(B, wrench, t_max, rng.uniform(0, T_MAX, 4))
        assert a.ok
        assert np.all(a.t >= 0.0) and np.all(a.t <= t_max)
        worst = max(worst, float(np.abs(a.achieved - wrench).max()))
    assert worst < 1e-6, worst
    assert alloc.fallback_count == 0
    assert alloc.inexact_count == 0


def test_roll_pitch_are_met_before_yaw():
    alloc = ControlAllocator()
    # Hover plus a large yaw demand the four rotors cannot deliver alongside roll and pitch.
    demand = HOVER + np.array([0.5, -0.8, 5.0, 0, 0, 0])
    a = alloc.allocate(B_NOM, demand, np.full(4, T_MAX), np.full(4, MD.hover_thrust_N))
    un = a.unallocated
    assert abs(un[2]) > 1.0  # yaw given up
    assert max(abs(un[0]), abs(un[1])) < 2e-3 * abs(un[2])
    assert abs(un[5]) < 0.05  # collective still met
    assert a.saturated.any()
    assert np.all(a.t >= 0) and np.all(a.t <= T_MAX)


def test_roll_pitch_are_met_before_thrust():
    alloc = ControlAllocator()
    demand = np.array([2.0, -3.0, 0.0, 0, 0, -140.0])  # more than 4 x 30 N and a big torque
    a = alloc.allocate(B_NOM, demand, np.full(4, T_MAX), np.full(4, T_MAX))
    un = a.unallocated
    assert un[5] < -15  # thrust short (force z demand is negative, achieved less negative)
    # Soft (weighted) priority: the torque shortfall is three orders below the thrust's.
    assert max(abs(un[0]), abs(un[1])) < 1e-3 * abs(un[5])
    assert np.all(a.t <= T_MAX) and np.all(a.t >= 0)


def test_random_infeasible_yaw_demands_keep_roll_pitch():
    """Random posture, a wrench some in-bounds thrusts make, plus yaw torque no thrusts can add:
    roll and pitch are still met (the yaw shortfall takes the error)."""
    rng = np.random.default_rng(1)
    alloc = ControlAllocator()
    ratios = []
    for _ in range(2000):
        B = _random_posture(rng)
        t_max = np.where(rng.random(4) < 0.3, rng.uniform(0.3, 1, 4), 1.0) * T_MAX
        wrench = B @ (rng.uniform(0, 1, 4) * t_max)
        wrench[2] += rng.choice([-1, 1]) * rng.uniform(20, 40)  # far beyond any yaw authority
        a = alloc.allocate(B, wrench, t_max, rng.uniform(0, T_MAX, 4))
        assert np.all(a.t >= 0.0) and np.all(a.t <= t_max)
        ratios.append(np.abs(a.unallocated[0:2]).max() / abs(a.unallocated[2]))
    assert np.median(ratios) < 1e-3
    assert np.percentile(ratios, 95) < 2e-2


def test_wild_demands_never_break_bounds():
    rng = np.random.default_rng(2)
    alloc = ControlAllocator()
    for _ in range(2000):
        B = _random_posture(rng)
        t_max = np.where(rng.random(4) < 0.3, rng.uniform(0, 1, 4), 1.0) * T_MAX
        wrench = B @ rng.uniform(-30, 60, 4) + rng.normal(0, 5, 6)
        a = alloc.allocate(B, wrench, t_max, rng.uniform(-10, 40, 4))
        assert a.ok
        assert np.all(a.t >= 0.0) and np.all(a.t <= t_max)
    assert alloc.inexact_count / alloc.solves < 0.01


def test_removed_rotor_keeps_roll_pitch_and_thrust():
    alloc = ControlAllocator()
    t_max = np.array([T_MAX, T_MAX, T_MAX, 0.0])  # rotor 4 lost
    a = alloc.allocate(B_NOM, HOVER, t_max, np.full(4, MD.hover_thrust_N))
    assert a.t[3] == 0.0
    np.testing.assert_allclose(a.unallocated[[0, 1, 5]], 0.0, atol=0.05)
    assert abs(a.unallocated[2]) > 1.0  # yaw cannot be held by three fixed rotors
    assert not a.saturated[3]  # a removed rotor is not "saturated"


def test_every_rotor_removed_gives_zero_thrust_and_keeps_allocating():
    # Two adjacent losses with the battery sagging can leave no rotor usable: the tick must
    # still answer (all zero, the whole demand unallocated), and the next one recover.
    alloc = ControlAllocator()
    a = alloc.allocate(B_NOM, HOVER, np.zeros(4), np.full(4, MD.hover_thrust_N))
    assert a.ok and np.array_equal(a.t, np.zeros(4))
    np.testing.assert_allclose(a.unallocated, HOVER)
    b = alloc.allocate(B_NOM, HOVER, np.full(4, T_MAX), np.full(4, MD.hover_thrust_N))
    np.testing.assert_allclose(b.t, MD.weight_N / 4, rtol=1e-6)


def test_agile_limits_allow_more_thrust():
    md = NOMINAL.with_limits(AGILE)
    alloc = ControlAllocator()
    demand = np.array([0, 0, 0, 0, 0, -160.0])
    a = alloc.allocate(B_NOM, demand, np.full(4, md.limits.thrust_max_N))
    np.testing.assert_allclose(a.t, 40.0, atol=1e-9)


def test_bad_input_holds_the_last_good_answer():
    alloc = ControlAllocator()
    good = alloc.allocate(B_NOM, HOVER, np.full(4, T_MAX))
    for wrench, B, t_max in ((np.full(6, np.nan), B_NOM, np.full(4, T_MAX)),
                             (HOVER, np.where(B_NOM > 0.3, np.inf, B_NOM), np.full(4, T_MAX)),
                             (HOVER, B_NOM, np.array([30, 30, np.nan, 30])),
                             (HOVER, B_NOM[:, :3], np.full(4, T_MAX))):
        a = alloc.allocate(B, wrench, t_max)
        assert not a.ok
        np.testing.assert_array_equal(a.t, good.t)
    assert alloc.bad_input_count == 4


def test_osqp_failure_falls_back_to_the_clipped_pseudo_inverse():
    alloc = ControlAllocator(config=AllocatorConfig(max_iter=1))  # OSQP cannot finish
    demand = HOVER + np.array([0.5, -0.8, 5.0, 0, 0, 0])
    a = alloc.allocate(B_NOM, demand, np.full(4, T_MAX))
    assert a.used_fallback and alloc.fallback_count == 1
    assert np.all(a.t >= 0) and np.all(a.t <= T_MAX)
    # The refinement still makes the answer exact when the demand is feasible.
    for _ in range(3):
        a = alloc.allocate(B_NOM, HOVER + np.array([0.2, 0.1, 0.05, 0, 0, 0]), np.full(4, T_MAX))
        np.testing.assert_allclose(a.achieved, HOVER + np.array([0.2, 0.1, 0.05, 0, 0, 0]), atol=1e-9)


def test_regulariser_chooses_among_equal_answers():
    """A degenerate posture (all legs straight down, rotors pointing fore/aft) leaves freedom:
    the answer then stays at the planned thrusts."""
    phi = np.full(4, math.pi / 2)
    B = effectiveness_matrix(MD, phi, np.zeros(4))
    alloc = ControlAllocator()
    t_pref = np.array([5.0, 5.0, 5.0, 5.0])
    a = alloc.allocate(B, B @ t_pref, np.full(4, T_MAX), t_pref)
    np.testing.assert_allclose(a.achieved, B @ t_pref, atol=1e-6)
    np.testing.assert_allclose(a.t, t_pref, atol=1e-3)
