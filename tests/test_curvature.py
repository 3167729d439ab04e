"""core.fields.curvature: the principal-direction baseline."""
import numpy as np
import pytest
from meshes import cube, grid, sphere, torus

from core.fields.curvature import CHORD_TOLERANCE, SIZE_GRADATION, chord_limited_sizes, curvature_field, default_edge_length, principal_targets
from core.fields.frame_field import line_angle_deg
from core.fields.singularities import field_singularities
from core.mesh import MeshError, edge_topology, validate


def test_torus_field_follows_principal_directions_within_5_degrees():
    mesh = validate(*torus(96, 48))
    ff = curvature_field(mesh, edge_length=0.1)
    p = ff.frames.p
    phi = np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], 1)
    err = line_angle_deg(ff.u, phi)
    err = np.minimum(err, 90 - err)  # a cross: u may follow either principal direction
    assert err.mean() < 5.0 and np.percentile(err, 99) < 5.0
    assert np.allclose(np.linalg.norm(ff.u, axis=1), 0.1) and np.allclose(np.linalg.norm(ff.v, axis=1), 0.1)  # smooth: no sharp turns
    assert np.allclose((ff.u * ff.v).sum(1), 0, atol=1e-12)


def test_open_grid_field_follows_the_boundary():
    V, F = grid(12, 9, quads=False)
    ff = curvature_field(validate(V, F))
    err = line_angle_deg(ff.u, np.array([[1.0, 0, 0]]))
    assert np.minimum(err, 90 - err).max() < 1.0


@pytest.mark.parametrize("edge_length", [-1.0, float("nan"), 1e300])
def test_bad_edge_length_is_refused(edge_length):
    mesh = validate(*torus(12, 6))
    with pytest.raises(MeshError) as err:
        curvature_field(mesh, edge_length=edge_length)
    assert err.value.code == "invalid_parameter"
    diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    assert np.isfinite(curvature_field(mesh, edge_length=50 * diagonal).u).all()  # long, but within the limit


def test_capsule_poles_are_split_into_valence_3_singularities():
    """Principal directions circle a capsule's poles (index +1, valence 0): the field must split them."""
    import trimesh

    capsule = trimesh.creation.capsule(height=2.0, radius=0.5, count=[48, 48])
    mesh = validate(np.asarray(capsule.vertices), np.asarray(capsule.faces))
    indices = [s["index"] for s in field_singularities(mesh, curvature_field(mesh))]
    assert max(abs(k) for k in indices) == 0.25
    assert sum(indices) == pytest.approx(2.0)  # Poincaré–Hopf on a sphere


def test_noise_on_an_umbilic_surface_is_not_trusted():
    """A noisy sphere's principal directions are noise: almost no face follows them; a torus's are real."""
    V, F = sphere(4)
    normals = V / np.linalg.norm(V, axis=1, keepdims=True)
    h = default_edge_length(validate(V, F))
    noisy = validate(V + 0.15 * h * np.random.default_rng(0).standard_normal((len(V), 1)) * normals, F)
    _, noisy_confidence = principal_targets(noisy, noisy.frames)
    donut = validate(*torus(64, 32))
    _, torus_confidence = principal_targets(donut, donut.frames)
    assert noisy_confidence.mean() < 0.05
    assert np.median(torus_confidence) > 0.3


def test_sizes_shrink_where_the_surface_turns_sharply():
    # a cube's 90° edges: a quad straddling one cuts the corner by (s/2)·sin 45°, which must stay
    # within the chord tolerance; away from the edges the size is the target, graded in between
    mesh = validate(*cube(8, quads=False))
    topo, frames = edge_topology(mesh.faces), mesh.frames
    h = 0.05
    size = chord_limited_sizes(mesh, frames, topo, h)
    ef = topo.edge_faces
    turn = np.arccos(np.clip((frames.n[ef[:, 0]] * frames.n[ef[:, 1]]).sum(1), -1, 1))
    at_edges = np.unique(ef[turn > 1.0])
    assert np.all(0.5 * size[at_edges] * np.sin(np.pi / 4) <= CHORD_TOLERANCE * mesh.bbox_diagonal() * (1 + 1e-9))
    assert size.max() == pytest.approx(h) and size[at_edges].max() < 0.5 * h
    ratio = size[ef[:, 0]] / size[ef[:, 1]]
    assert np.all(np.maximum(ratio, 1 / ratio) <= SIZE_GRADATION * (1 + 1e-9))
