"""core.quality.report: the quad-mesh quality report on meshes whose answers are known."""
import numpy as np
from meshes import cube, grid, torus

from core.quality.report import aspect_ratios, corner_angles_deg, hausdorff, histogram, quality_report


def test_unit_grid_is_perfect():
    V, Q = grid(6, 4)
    assert np.allclose(corner_angles_deg(V, Q), 90.0)
    assert np.allclose(aspect_ratios(V, Q), 1.0)
    Vt, Ft = grid(6, 4, quads=False)
    rep = quality_report(Vt, Ft, V, Q, samples=2000)
    assert rep["faces"] == 24 and rep["vertices"] == 35
    assert rep["irregular_vertices"]["total"] == 0
    assert rep["hausdorff"]["two_sided"] < 1e-9
    assert rep["corner_angle_deviation_deg"]["max"] < 1e-6
    assert rep["corner_angle_deviation_deg"]["histogram"]["counts"][0] == 24 * 4
    assert rep["aspect_ratio"]["histogram"]["counts"][0] == 24


def test_sheared_and_stretched_quads_are_measured():
    V, Q = grid(4, 4, shear=1.0)  # parallelograms with 45° / 135° corners
    dev = np.abs(corner_angles_deg(V, Q) - 90.0)
    assert np.allclose(dev, 45.0)
    V2, Q2 = grid(4, 4)
    V2 = V2 * np.array([3.0, 1.0, 1.0])
    assert np.allclose(aspect_ratios(V2, Q2), 3.0)


def test_cube_irregular_vertices_by_valence():
    V, Q = cube(4)
    Vt, Ft = cube(4, quads=False)
    rep = quality_report(Vt, Ft, V, Q, samples=2000)
    assert rep["irregular_vertices"] == {"total": 8, "by_valence": {"3": 8}}
    assert rep["topology"]["closed"] and rep["topology"]["euler_characteristic"] == 2


def test_hausdorff_detects_displacement_relative_to_diagonal():
    Vt, Ft = torus(quads=False)
    V, Q = torus(quads=True)
    diag = float(np.linalg.norm(Vt.max(0) - Vt.min(0)))
    moved = V.copy()
    moved[0] += np.array([0.1 * diag, 0.0, 0.0])  # vertex 0 (outer equator) pulled outward along its normal
    h = hausdorff(Vt, Ft, moved, Q, samples=5000)
    # the moved vertex is sampled itself, so the quad->input side sees (almost) the full offset
    assert 0.05 < h["quad_to_input"] <= 0.1 + 1e-9
    assert h["two_sided"] >= h["quad_to_input"]
    assert h["input_to_quad"] < h["quad_to_input"]
    assert hausdorff(Vt, Ft, V, Q, samples=2000)["two_sided"] < 1e-9


def test_histogram_puts_overflow_in_last_bin():
    h = histogram(np.array([0.5, 1.5, 99.0]), (0.0, 1.0, 2.0))
    assert h == {"edges": [0.0, 1.0, 2.0], "counts": [1, 2]}


def test_empty_quad_mesh_report():
    Vt, Ft = grid(2, 2, quads=False)
    rep = quality_report(Vt, Ft, np.zeros((0, 3)), np.zeros((0, 4), int))
    assert rep["faces"] == 0 and rep["hausdorff"] is None
