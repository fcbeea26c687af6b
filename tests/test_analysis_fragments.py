"""Fragments of hand-built systems whose answer can be counted."""

import numpy as np
import pandas as pd
import pytest

from analysis import FragmentAnalysis, find_fragments, fragments_after_breaks
from analysis.fragments import CATALOG_COLUMNS


def chain(n, start_id=1):
    """Bonds (atom ids) of a chain start_id .. start_id+n-1."""
    ids = np.arange(start_id, start_id + n)
    return np.column_stack([ids[:-1], ids[1:]])


def test_two_fragments_of_3_and_5():
    bonds = np.vstack([chain(3, 1), chain(5, 4)])
    labels, sizes = find_fragments(8, bonds - 1)
    assert sizes.tolist() == [5, 3]
    assert labels.tolist() == [1, 1, 1, 0, 0, 0, 0, 0]


def test_chain_broken_in_the_middle():
    bonds = chain(6)
    broken = bonds[np.any(bonds != [3, 4], axis=1)]
    assert len(broken) == 4
    labels, sizes = find_fragments(6, broken - 1)
    assert sizes.tolist() == [3, 3]
    assert labels.tolist() == [0, 0, 0, 1, 1, 1]  # equal size: first element decides


def test_isolated_elements_are_fragments_of_one():
    labels, sizes = find_fragments(4, np.zeros((0, 2), int))
    assert sizes.tolist() == [1, 1, 1, 1]
    assert sorted(labels.tolist()) == [0, 1, 2, 3]


def test_numbering_independent_of_bond_order_and_duplicates():
    bonds = np.vstack([chain(3, 1), chain(5, 4)])
    shuffled = np.vstack([bonds[::-1][:, ::-1], bonds[:2]])
    assert np.array_equal(find_fragments(8, bonds - 1)[0], find_fragments(8, shuffled - 1)[0])


def test_equal_sizes_ordered_by_mass():
    # two pairs; the second is heavier, so it is fragment 0
    labels, sizes = find_fragments(4, np.array([[0, 1], [2, 3]]), masses=np.array([1.0, 1.0, 2.0, 2.0]))
    assert labels.tolist() == [1, 1, 0, 0]


def _system():
    """Fragment A: ids 1-3, masses 1, 2, 3; fragment B: ids 4-8 (mass 1 each);
    id 9 alone. Total momentum zero, so the centre-of-mass frame is the input frame."""
    ids = np.arange(1, 10)
    m = np.array([1, 2, 3, 1, 1, 1, 1, 1, 2], dtype=float)
    x = np.zeros((9, 3))
    x[:3, 0] = [0, 1, 2]
    x[3:8, 1] = np.arange(5) + 10
    x[8] = [-5, -5, -5]
    v = np.zeros((9, 3))
    v[:3] = [[6, 0, 0], [0, 3, 0], [0, 0, 2]]        # p_A = (6, 6, 6), M_A = 6 -> V_A = (1, 1, 1)
    v[3:8] = [[-1, 0, 0], [-1, 0, 0], [-1, 0, 0], [-1, 0, 0], [-1, -1, 0]]  # p_B = (-5, -1, 0)
    v[8] = [-0.5, -2.5, -3.0]                        # p_9 = (-1, -5, -6): total 0
    bonds = np.vstack([chain(3, 1), chain(5, 4)])
    return ids, m, x, v, bonds


def test_catalog_against_hand_computation():
    ids, m, x, v, bonds = _system()
    res = FragmentAnalysis(ids, m, x, v, bonds).run().results
    cat = res.catalog
    assert list(cat.columns) == CATALOG_COLUMNS
    assert cat["n_elements"].tolist() == [5, 3, 1]
    assert cat["mass_kg"].tolist() == [5.0, 6.0, 2.0]
    np.testing.assert_allclose(res.com_velocity, 0.0, atol=1e-15)
    a = cat.iloc[1]
    np.testing.assert_allclose([a.vx_m_s, a.vy_m_s, a.vz_m_s], [1, 1, 1])
    np.testing.assert_allclose(a.speed_m_s, np.sqrt(3))
    np.testing.assert_allclose([a.azimuth_deg, a.elevation_deg], [45.0, np.degrees(np.arctan(1 / np.sqrt(2)))])
    b = cat.iloc[0]
    np.testing.assert_allclose([b.vx_m_s, b.vy_m_s, b.vz_m_s], [-1.0, -0.2, 0.0])
    # centre of mass of A in the whole system's centre-of-mass frame
    com = m @ x / m.sum()
    np.testing.assert_allclose([a.x_m, a.y_m, a.z_m], np.array([(0 + 2 + 6) / 6, 0, 0]) - com)
    assert cat["first_atom_id"].tolist() == [4, 1, 9]
    assert res.labels.tolist() == [2, 2, 2, 1, 1, 1, 1, 1, 3]
    np.testing.assert_allclose(res.momentum, 0.0, atol=1e-12)


def test_centre_of_mass_frame_is_taken_whatever_the_input_frame():
    ids, m, x, v, bonds = _system()
    shift_v, shift_x = np.array([100.0, -20.0, 7.0]), np.array([1.0, 2.0, 3.0])
    a = FragmentAnalysis(ids, m, x, v, bonds).run().results.catalog
    b = FragmentAnalysis(ids, m, x + shift_x, v + shift_v, bonds).run().results
    np.testing.assert_allclose(b.com_velocity, shift_v)
    cols = ["x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "speed_m_s", "azimuth_deg", "elevation_deg"]
    np.testing.assert_allclose(b.catalog[cols].to_numpy(), a[cols].to_numpy(), atol=1e-12)


def test_input_order_does_not_matter():
    ids, m, x, v, bonds = _system()
    p = np.random.default_rng(3).permutation(len(ids))
    a = FragmentAnalysis(ids, m, x, v, bonds).run().results.catalog
    b = FragmentAnalysis(ids[p], m[p], x[p], v[p], bonds).run().results.catalog
    # the same fragments; sums in another order may differ in the last bit
    # (numpy's SIMD summation depends on memory alignment)
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "velocity, azimuth, elevation",
    [
        ([1, 0, 0], 0.0, 0.0),
        ([0, 1, 0], 90.0, 0.0),
        ([-1, 0, 0], 180.0, 0.0),
        ([0, -1, 0], -90.0, 0.0),
        ([0, 0, 1], 0.0, 90.0),
        ([0, 0, -1], 0.0, -90.0),
        ([1, 1, np.sqrt(2)], 45.0, 45.0),
        ([-1, -1, -np.sqrt(2)], -135.0, -45.0),
        ([np.cos(np.radians(18)), np.sin(np.radians(18)), 0], 18.0, 0.0),
    ],
)
def test_angles_of_fragments_moving_along_known_directions(velocity, azimuth, elevation):
    # a pair moving along `velocity` and an equal pair moving the opposite way
    ids = np.arange(1, 5)
    m = np.ones(4)
    x = np.array([[0, 0, 0], [1, 0, 0], [10, 0, 0], [11, 0, 0]], float)
    u = 250.0 * np.asarray(velocity, float)
    v = np.array([u, u, -u, -u])
    cat = FragmentAnalysis(ids, m, x, v, [[1, 2], [3, 4]]).run().results.catalog
    row = cat[cat["first_atom_id"] == 1].iloc[0]
    np.testing.assert_allclose(row.azimuth_deg, azimuth, atol=1e-9)
    np.testing.assert_allclose(row.elevation_deg, elevation, atol=1e-9)
    np.testing.assert_allclose(row.speed_m_s, np.linalg.norm(u))


def test_results_before_run_raise():
    ids, m, x, v, bonds = _system()
    with pytest.raises(RuntimeError, match=r"call run\(\) first"):
        FragmentAnalysis(ids, m, x, v, bonds).results


def test_bad_input_is_refused():
    ids, m, x, v, bonds = _system()
    with pytest.raises(ValueError, match=r"positions must have shape \(9, 3\)"):
        FragmentAnalysis(ids, m, x[:, :2], v, bonds)
    with pytest.raises(ValueError, match="masses must be positive"):
        FragmentAnalysis(ids, -m, x, v, bonds)
    with pytest.raises(ValueError, match="atom ids must be unique"):
        FragmentAnalysis(np.ones(9), m, x, v, bonds)
    with pytest.raises(ValueError, match="atom id 42, which is not in the snapshot"):
        FragmentAnalysis(ids, m, x, v, [[1, 42]]).run()


def test_fragments_implied_by_break_record():
    ids = np.arange(1, 9)
    initial = np.vstack([chain(8)])
    assert fragments_after_breaks(ids, initial, np.zeros((0, 2), int)) == 1
    assert fragments_after_breaks(ids, initial, [[4, 3]]) == 2       # order of the pair irrelevant
    assert fragments_after_breaks(ids, initial, [[3, 4], [5, 6], [7, 8]]) == 4
