"""The shared posture term: mass properties and B about the centre of mass at the quantised
posture, independent of who asks first, recomputed only when the posture moves."""
import numpy as np

from flightstack.lib.allocation.effectiveness import shift_moments
from flightstack.lib.allocation.mass_properties import mass_properties
from flightstack.lib.allocation.posture import QUANTUM_RAD, PostureTerms
from flightstack.model.m4 import NOMINAL, effectiveness_matrix


def test_term_is_the_mass_properties_and_b_at_the_quantised_posture():
    rng = np.random.default_rng(3)
    terms = PostureTerms(NOMINAL)
    for _ in range(20):
        phi, psi = rng.uniform(0, 1.5, 4), rng.uniform(0, 1.5, 4)
        t = terms.at(phi, psi)
        assert np.abs(t.phi - phi).max() <= QUANTUM_RAD / 2 + 1e-12
        mp = mass_properties(NOMINAL, t.phi, t.psi)
        np.testing.assert_array_equal(t.mass.com_B, mp.com_B)
        np.testing.assert_array_equal(t.mass.inertia_com_B, mp.inertia_com_B)
        for k in ("point_mass_kg", "point_r_B", "point_dr_dphi", "point_leg"):  # the detector's point masses
            np.testing.assert_array_equal(getattr(t.mass, k), getattr(mp, k))
        # The compiled term sums c x F in its own order: equal to rounding.
        np.testing.assert_allclose(t.B_c, shift_moments(effectiveness_matrix(NOMINAL, t.phi, t.psi), mp.com_B),
                                   rtol=1e-14, atol=1e-15)


def test_shared_term_does_not_depend_on_who_asked_first():
    phi, psi = np.full(4, 0.3001), np.full(4, 0.1)
    a, b = PostureTerms(NOMINAL), PostureTerms(NOMINAL)
    a.at(phi + 0.0003, psi)  # another module asked first, a little off in the same quantum
    np.testing.assert_array_equal(a.at(phi, psi).B_c, b.at(phi, psi).B_c)
    assert a.computed == 1  # ... and the second ask was served from the cache
    a.at(phi + 0.002, psi)
    assert a.computed == 2  # two quanta away: recomputed


def test_mass_properties_symmetric_positive():
    phi, psi = np.array([0.2, 0.9, 0.4, 0.1]), np.array([0.5, 0.0, 1.2, 0.3])
    mp = mass_properties(NOMINAL, phi, psi)
    assert abs(mp.mass_kg - NOMINAL.mass_kg) < 1e-12
    assert np.array_equal(mp.inertia_com_B, mp.inertia_com_B.T)
    assert np.all(np.linalg.eigvalsh(mp.inertia_com_B) > 0)
    assert mp.point_r_B.shape == (8, 3) and list(mp.point_leg) == [0, 0, 1, 1, 2, 2, 3, 3]
    # the centre of mass is the mass-weighted mean of the body (at O) and the point masses
    np.testing.assert_allclose(mp.com_B, (mp.point_mass_kg[:, None] * mp.point_r_B).sum(axis=0) / mp.mass_kg,
                               atol=1e-15)


def test_batch_is_posture_term_at_each_perturbed_posture_bit_for_bit():
    # The envelope search's forward differences: one compiled call, the same values.
    from flightstack.lib.allocation.posture import effectiveness_batch, posture_term
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, h = rng.uniform(0, 1.5, 8), 1e-7
        Bs = effectiveness_batch(NOMINAL, q, h)
        assert Bs.shape == (9, 6, 4)
        for k in range(9):
            qk = q.copy()
            if k > 0:
                qk[k - 1] += h
            np.testing.assert_array_equal(Bs[k], posture_term(NOMINAL, qk[:4], qk[4:])[1])


def test_the_same_arrays_again_are_the_same_term_new_values_a_new_one():
    terms = PostureTerms(NOMINAL)
    phi, psi = np.full(4, 0.4), np.full(4, 0.1)
    t = terms.at(phi, psi)
    assert terms.at(phi, psi) is t and terms.computed == 1
    moved = terms.at(np.full(4, 0.6), psi)
    assert moved is not t and terms.computed == 2 and moved.phi[0] == 0.6
    assert terms.at(phi.copy(), psi).phi[0] == 0.4 and terms.computed == 3
