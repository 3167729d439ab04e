"""core.fields.pole_split: poles that smoothness cannot split (flat caps whose rim the field follows)."""
import numpy as np
import pytest
import trimesh

from core.fields.curvature import curvature_field
from core.mesh import validate
from core.mesh.mirror_plane import MirrorPlane
from core.pipeline import FieldRequest, QuadRequest, find_symmetry, run


def _capped_cylinder():
    """A CAD cylinder: flat caps meeting the side at a crease, each cap a subdivided fan with interior vertices."""
    cylinder = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=32).subdivide().subdivide()
    return validate(np.asarray(cylinder.vertices), np.asarray(cylinder.faces))


def _indices(field):
    return sorted(s["index"] for s in field.singularities)


def test_unsplit_caps_keep_a_pole_each():
    """What the split is for: smoothness with the rim held leaves one index +1 pole at each cap's centre."""
    mesh = _capped_cylinder()
    field = curvature_field(mesh, split_poles=False)
    assert _indices(field) == [1.0, 1.0]
    assert all(abs(abs(s["position"][2]) - 1.0) < 1e-9 for s in field.singularities)  # the two centres


def test_each_cap_pole_becomes_four_quarter_cones_inside_the_cap():
    mesh = _capped_cylinder()
    field = curvature_field(mesh)
    assert _indices(field) == [0.25] * 8  # Poincaré–Hopf: 2 on a sphere-like surface
    positions = np.array([s["position"] for s in field.singularities])
    assert np.allclose(np.abs(positions[:, 2]), 1.0)  # on the flat caps
    radii = np.linalg.norm(positions[:, :2], axis=1)
    assert (radii > 0.15).all() and (radii < 0.85).all()  # apart from the centre, off the held rim


def test_split_in_mirror_pairs_where_the_field_will_be_averaged():
    mesh = _capped_cylinder()
    plane = MirrorPlane(np.array([1.0, 0.0, 0.0]), 0.0)  # through the axis: the poles lie on it, left to the layout
    assert _indices(curvature_field(mesh, mirror=plane)) == [1.0, 1.0]
    plane = MirrorPlane(np.array([0.0, 0.0, 1.0]), 0.0)  # between the caps: each pole's twin is the other
    positions = np.array([s["position"] for s in curvature_field(mesh, mirror=plane).singularities])
    assert len(positions) == 8
    twins = plane.reflect(positions)
    gap = np.linalg.norm(twins[:, None] - positions[None], axis=2).min(axis=1)
    assert gap.max() < 1e-6


@pytest.mark.parametrize("symmetry", ["none", "auto"])
def test_a_capped_cylinder_gets_a_clean_quad_mesh(symmetry):
    mesh = _capped_cylinder()
    out = run(mesh, FieldRequest("curvature"), QuadRequest(symmetry=symmetry))
    assert out.quads.shape[1] == 4 and len(out.quads) > 500
    topology = out.quality["topology"]
    assert topology["closed"] and topology["manifold_edges"] and topology["consistently_oriented"]
    assert topology["euler_characteristic"] == 2
    assert out.report["flipped_triangles"] == 0
    valence = np.bincount(out.quads.ravel(), minlength=len(out.vertices))
    assert sorted(valence[valence != 4]) == [3] * 8  # a cube's layout: four valence-3 vertices per cap
    if symmetry == "auto":
        assert find_symmetry(mesh, "auto").plane is not None


def _coarse_vase():
    """A revolved profile as CAD tools export it: fans of long triangles around the axis at both ends."""
    profile = np.array([[0, 0], [0.6, 0], [0.7, 0.3], [0.4, 0.8], [0.5, 1.4], [0, 1.5]])
    vase = trimesh.creation.revolve(profile, sections=48)
    return validate(np.asarray(vase.vertices), np.asarray(vase.faces))


def test_a_pole_whose_fan_leaves_no_free_ring_sends_its_cones_to_its_neighbours():
    mesh = _coarse_vase()
    assert max(abs(s["index"]) for s in curvature_field(mesh, split_poles=False).singularities) == 1.0
    assert _indices(curvature_field(mesh)) == [0.25] * 8


def test_a_symmetric_layout_that_cannot_be_parametrized_gives_the_whole_meshs_quads_and_says_why():
    """The vase's poles lie on its mirror planes, where the half-mesh layout must take them; on fans it cannot."""
    mesh = _coarse_vase()
    out = run(mesh, FieldRequest("curvature"), QuadRequest(symmetry="auto"))
    symmetry = out.report["symmetry"]
    assert not symmetry["enforced"] and symmetry["reason"].startswith("symmetry not enforced: the half could not be parametrized")
    assert _indices(out.field) == [0.25] * 8  # the field without the plane: its poles split
    topology = out.quality["topology"]
    assert topology["closed"] and topology["manifold_edges"] and out.report["flipped_triangles"] == 0
    valence = np.bincount(out.quads.ravel(), minlength=len(out.vertices))
    assert sorted(valence[valence != 4]) == [3] * 8


def test_halves_that_cannot_be_welded_give_quads_from_the_field_without_the_plane(monkeypatch):
    """The mirror-averaged field leaves poles on the plane unsplit (the half takes them on its border); the
    asymmetric quad mesh made instead must not follow it."""
    import core.quadrangulate.symmetric as symmetric
    from core.errors import MeshError

    def refuse(*args, **kwargs):
        raise MeshError("symmetry_failed", "The halves could not be welded.")

    monkeypatch.setattr(symmetric, "mirror_weld", refuse)
    out = run(_capped_cylinder(), FieldRequest("curvature"), QuadRequest(symmetry="x"))  # a plane through the axis
    assert not out.report["symmetry"]["enforced"] and "could not be welded" in out.report["symmetry"]["reason"]
    assert _indices(out.field) == [0.25] * 8
    assert out.report["flipped_triangles"] == 0
    valence = np.bincount(out.quads.ravel(), minlength=len(out.vertices))
    assert sorted(valence[valence != 4]) == [3] * 8


def _wine_glass():
    """A revolved wine glass with a bowl wall of 0.02 (5504 triangles): its mirrored half folds hundreds of
    triangles at the rim, the whole mesh none."""
    bowl_z = np.linspace(1.0, 2.0, 20)
    bowl_r = 0.05 + 0.55 * np.sin(np.pi * (bowl_z - 1.0) / 1.6)
    outside = [(0, 0), (0.6, 0), (0.6, 0.04), (0.08, 0.1), (0.05, 0.3), (0.05, 1.0), *zip(bowl_r[1:], bowl_z[1:])]
    inside = [(r - 0.02, z) for r, z in zip(bowl_r[::-1], bowl_z[::-1]) if r > 0.02][:-1] + [(0, 1.05)]
    glass = trimesh.creation.revolve(np.array(outside + inside), sections=64)
    return validate(np.asarray(glass.vertices), np.asarray(glass.faces))


def test_a_mirrored_half_that_folds_gives_way_to_the_whole_mesh_when_that_folds_less():
    mesh = _wine_glass()
    assert find_symmetry(mesh, "auto").plane is not None
    out = run(mesh, FieldRequest("curvature"), QuadRequest(symmetry="auto"))
    symmetry = out.report["symmetry"]
    assert not symmetry["enforced"] and symmetry["reason"].startswith("symmetry not enforced: the mirrored half folded")
    assert out.report["flipped_triangles"] == 0
    assert out.quality["topology"]["closed"] and out.quality["topology"]["manifold_edges"]
