"""Mirror symmetry: the plane found, the half cut at it, the mirror-averaged field and the exactly symmetric quads."""
from __future__ import annotations

import numpy as np
import pytest
from meshes import mirror_blob
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from core.errors import MeshError
from core.fields.frame_field import FrameField
from core.fields.mirror import mirror_averaged
from core.mesh import TriMesh
from core.mesh.halve import cut_at_plane
from core.mesh.mirror_plane import SYMMETRY_RESIDUAL, MirrorPlane, find_mirror_plane
from core.mesh.quadmesh import topology_report, valences
from core.pipeline import FieldRequest, QuadRequest, run

TURN = Rotation.from_euler("xyz", [25.0, -40.0, 70.0], degrees=True).as_matrix()
SHIFT = np.array([0.3, -1.2, 2.0])


@pytest.fixture(scope="module")
def blob() -> TriMesh:
    """The blob turned and moved, so its plane is neither through the origin nor along an axis."""
    V, F = mirror_blob()
    return TriMesh(V @ TURN.T + SHIFT, F)


@pytest.fixture(scope="module")
def lopsided() -> TriMesh:
    return TriMesh(*mirror_blob(lopsided=0.5))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(min(1.0, abs(float(a @ b)) / np.linalg.norm(a) / np.linalg.norm(b)))))


def test_auto_finds_the_one_mirror_plane_of_a_turned_moved_mesh(blob):
    fit = find_mirror_plane(blob)
    assert fit.symmetric and fit.residual < SYMMETRY_RESIDUAL
    assert _angle_deg(fit.plane.normal, TURN[:, 0]) < 0.5
    # the plane passes through the turned origin (the blob's plane is x = 0 before the move)
    assert abs(fit.plane.signed_distance(SHIFT[None])[0]) < 0.01


def test_an_asymmetric_mesh_has_no_plane_under_auto_but_gets_the_axis_it_is_given(lopsided):
    fit = find_mirror_plane(lopsided)
    assert not fit.symmetric and fit.plane is None and fit.residual > SYMMETRY_RESIDUAL
    given = find_mirror_plane(lopsided, "y")
    assert given.symmetric and np.allclose(np.abs(given.plane.normal), [0, 1, 0])
    with pytest.raises(MeshError) as err:
        find_mirror_plane(lopsided, "w")
    assert err.value.code == "invalid_parameter"


def test_the_half_is_cut_exactly_along_the_plane(blob):
    plane = find_mirror_plane(blob).plane
    half = cut_at_plane(blob, plane)
    V, F = half.mesh.vertices, half.mesh.faces
    assert (plane.signed_distance(V) >= -1e-9).all()
    topo = topology_report(F, len(V))  # triangles work as 3-gons here
    assert topo["manifold_edges"] and topo["consistently_oriented"] and not topo["closed"]
    boundary = half.mesh.boundary_vertices
    assert np.abs(plane.signed_distance(V[boundary])).max() < 1e-9
    assert abs(half.mesh.frames.area.sum() - 0.5 * blob.frames.area.sum()) < 0.02 * blob.frames.area.sum()
    # each face lies in the plane of the face it was cut from (but for the faces at vertices snapped onto the plane)
    alignment = np.abs((half.mesh.frames.n * blob.frames.n[half.parent_face]).sum(1))
    assert np.median(alignment) > 1 - 1e-12 and alignment.min() > 0.99


def test_the_mirror_averaged_field_is_mirror_consistent_and_keeps_a_symmetric_field():
    V, F = mirror_blob(remesh_faces=None)  # an icosphere's triangles are themselves mirror-symmetric in x = 0
    mesh = TriMesh(V, F)
    plane = MirrorPlane(np.array([1.0, 0.0, 0.0]), 0.0)
    rng = np.random.default_rng(0)
    world = rng.normal(size=(mesh.num_faces, 3))
    raw = FrameField.from_world(mesh.frames, world, np.cross(mesh.frames.n, world) * 1.3)
    avg = mirror_averaged(mesh, raw, plane)
    partner = cKDTree(mesh.frames.p).query(plane.reflect(mesh.frames.p))[1]
    # the average at f and at its partner are mirror images, up to the frame's symmetries
    mu, mv = plane.reflect_vectors(avg.u[partner]), plane.reflect_vectors(avg.v[partner])
    u, v = avg.u, avg.v
    same = lambda a, b: np.abs((a * b).sum(1)) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)  # noqa: E731
    matched = np.maximum(np.minimum(same(u, mu), same(v, mv)), np.minimum(same(u, mv), same(v, mu)))
    assert np.quantile(matched, 0.99) > 1 - 1e-9 and matched.min() > 0.999
    again = mirror_averaged(mesh, avg, plane)
    assert np.allclose(np.abs((again.u * avg.u).sum(1)) / np.linalg.norm(avg.u, axis=1) ** 2, 1.0, atol=1e-6)


def _partners(vertices: np.ndarray, quads: np.ndarray, plane: MirrorPlane) -> tuple[float, float]:
    edge = np.median(np.linalg.norm(vertices[quads] - vertices[np.roll(quads, -1, axis=1)], axis=2))
    distance, partner = cKDTree(vertices).query(plane.reflect(vertices))
    ok = distance <= 0.01 * edge
    val = valences(quads, len(vertices))
    return float(ok.mean()), float((ok & (val[partner] == val)).mean())


def test_auto_symmetry_gives_an_exactly_mirrored_closed_quad_mesh(blob):
    out = run(blob, FieldRequest("curvature"), QuadRequest(target_faces=1500, symmetry="auto"))
    sym = out.report["symmetry"]
    assert sym["enforced"] and sym["requested"] == "auto" and sym["reason"] is None
    plane = MirrorPlane(np.asarray(sym["plane"]["normal"]), sym["plane"]["offset"])
    assert _partners(out.vertices, out.quads, plane) == (1.0, 1.0)
    topo = out.quality["topology"]
    assert topo["closed"] and topo["manifold_edges"] and topo["consistently_oriented"] and topo["components"] == 1
    assert out.quality["symmetry"]["mirrored_vertex_fraction"] == 1.0
    assert out.quality["symmetry"]["matching_valence_fraction"] == 1.0
    assert 1000 <= len(out.quads) <= 2000 and len(out.quads) % 2 == 0
    assert out.report["faces"] == len(out.quads) and out.report["mirror"]["half_quads"] * 2 == len(out.quads)
    assert out.quality["hausdorff"]["two_sided"] < 0.02
    assert out.field.provenance.get("mirror_averaged") is True


def test_no_symmetry_found_gives_the_same_quads_as_none(lopsided):
    auto = run(lopsided, FieldRequest("curvature"), QuadRequest(target_faces=800, symmetry="auto"))
    none = run(lopsided, FieldRequest("curvature"), QuadRequest(target_faces=800, symmetry="none"))
    assert not auto.report["symmetry"]["enforced"] and auto.report["symmetry"]["reason"].startswith("no symmetry")
    assert auto.quality["symmetry"]["plane"] is None and auto.quality["symmetry"]["mirrored_vertex_fraction"] is None
    assert np.array_equal(auto.vertices, none.vertices) and np.array_equal(auto.quads, none.quads)


@pytest.mark.parametrize("mirrored", [True, False])
def test_a_symmetric_layout_is_used_only_where_every_piece_has_its_mirror_image(mirrored):
    from meshes import sphere

    from core.pipeline import find_symmetry

    V, F = mirror_blob()
    S, G = sphere(2)
    eyes = [(S * 0.05 + [x, 1.2, 0.7], G + len(V) + k * len(S)) for k, x in enumerate([0.25, -0.25 if mirrored else 0.1])]
    mesh = TriMesh(np.vstack([V] + [e[0] for e in eyes]), np.vstack([F] + [e[1] for e in eyes]))
    outcome = find_symmetry(mesh, "auto")
    if mirrored:
        assert outcome.plane is not None, outcome.reason
    else:  # the eyes weigh too little in the plane's residual to spoil it, but one of them has no mirror image
        assert outcome.plane is None and "pieces have no mirror image" in outcome.reason


def test_an_unknown_symmetry_is_an_invalid_parameter(blob):
    with pytest.raises(MeshError) as err:
        run(blob, FieldRequest("curvature"), QuadRequest(symmetry="mirror"))
    assert err.value.code == "invalid_parameter"


@pytest.mark.parametrize("request_args", [{"target_faces": 0}, {"target_faces": -5}, {"target_faces": 2.5}, {"scale": 0.0},
                                          {"scale": float("nan")}, {"time_limit": 0.0}, {"time_limit": float("nan")}])
def test_sizes_and_limits_no_quad_mesh_can_meet_are_invalid_parameters(request_args):
    with pytest.raises(MeshError) as err:
        QuadRequest(**request_args)
    assert err.value.code == "invalid_parameter"


def test_a_given_fields_singularity_record_is_not_trusted_by_the_symmetric_layout(blob):
    from core.fields.curvature import curvature_field
    from core.fields.singularities import field_singularities

    given = curvature_field(blob)
    own = field_singularities(blob, given)
    given.singularities = [{"vertex": 0, "index": 1.0}]  # a record that does not describe the field
    out = run(blob, FieldRequest(), QuadRequest(target_faces=1500, symmetry="auto", quality=False), given_field=given)
    assert out.report["symmetry"]["enforced"]
    assert [r["vertex"] for r in out.field.singularities] == [r["vertex"] for r in own]


def test_an_open_mesh_keeps_its_own_boundary_and_is_mirrored():
    V, F = mirror_blob()
    keep = V[F].mean(axis=1)[:, 1] > -1.0  # the bottom cut off: a boundary loop across the plane
    used, F = np.unique(F[keep], return_inverse=True)
    mesh = TriMesh(V[used], F.reshape(-1, 3))
    out = run(mesh, FieldRequest("curvature"), QuadRequest(target_faces=1200, symmetry="auto"))
    assert out.report["symmetry"]["enforced"], out.report["symmetry"]
    topo = out.quality["topology"]
    assert topo["manifold_edges"] and topo["consistently_oriented"] and not topo["closed"] and topo["components"] == 1
    assert out.quality["symmetry"]["mirrored_vertex_fraction"] == 1.0


def test_a_half_that_stops_short_of_the_plane_is_detected_and_its_hole_filled(blob):
    from core.fields.mirror import restricted
    from core.pipeline import compute_field
    from core.quadrangulate import quadrangulate
    from core.quadrangulate.symmetric import _with_gaps_filled, mirror_weld, stops_short

    plane = find_mirror_plane(blob).plane
    half = cut_at_plane(blob, plane)
    result = quadrangulate(half.mesh, restricted(compute_field(blob, FieldRequest("curvature")), half), target_faces=500)
    none = np.zeros((0, 3))
    assert not stops_short(result.vertices, result.quads, plane, none)
    weld = mirror_weld(result.vertices, result.quads, plane)
    V, Q = weld.vertices, weld.quads
    assert weld.welded_vertices > 0 and len(Q) == 2 * len(result.quads) and topology_report(Q, len(V))["closed"]
    assert weld.topology == topology_report(Q, len(V))
    # without the quads at one welded vertex, the half stops short of the plane there
    at_plane = np.nonzero(np.abs(plane.signed_distance(result.vertices)) < 1e-9)[0][0]
    notched = result.quads[~(result.quads == at_plane).any(axis=1)]
    assert stops_short(result.vertices, notched, plane, none)
    weld = mirror_weld(result.vertices, notched, plane)
    V, Q = weld.vertices, weld.quads
    assert not topology_report(Q, len(V))["closed"]
    V, Q, holes, _ = _with_gaps_filled(blob, V, Q)
    assert holes["holes_filled"] == 1 and topology_report(Q, len(V))["closed"]


def test_halves_that_cannot_be_welded_give_the_asymmetric_quads_and_say_why(blob, monkeypatch):
    import core.quadrangulate.symmetric as symmetric

    def refuse(*args, **kwargs):
        raise MeshError("symmetry_failed", "The halves could not be welded.")

    monkeypatch.setattr(symmetric, "mirror_weld", refuse)
    out = run(blob, FieldRequest("curvature"), QuadRequest(target_faces=800, symmetry="auto"))
    assert not out.report["symmetry"]["enforced"] and "could not be welded" in out.report["symmetry"]["reason"]
    assert out.quality["topology"]["closed"] and out.quality["symmetry"]["plane"] is None


@pytest.mark.slow
def test_the_makehuman_body_gets_its_sagittal_plane_and_an_exactly_mirrored_learned_layout():
    from meshes import MAKEHUMAN, body_triangles

    from core.mesh import validate

    if not MAKEHUMAN.exists():
        pytest.skip("MakeHuman assets missing (../shared/makehuman)")
    mesh = validate(*body_triangles(40000))
    out = run(mesh, FieldRequest("learned", up=[0.0, 1.0, 0.0], forward=[0.0, 0.0, 1.0]), QuadRequest(symmetry="auto"))
    plane = out.report["symmetry"]["plane"]
    assert out.report["symmetry"]["enforced"] and _angle_deg(np.asarray(plane["normal"]), np.array([1.0, 0.0, 0.0])) < 1.0
    assert out.quality["symmetry"]["mirrored_vertex_fraction"] >= 0.995
    assert out.quality["symmetry"]["matching_valence_fraction"] >= 0.995
    topo = out.quality["topology"]
    assert topo["closed"] and topo["manifold_edges"] and topo["consistently_oriented"] and topo["components"] == 1
    assert 45_000 <= len(out.quads) <= 80_000 and out.quality["hausdorff"]["two_sided"] < 0.01


def test_cones_within_three_quarters_of_a_quad_edge_of_the_plane_are_moved_onto_it(blob):
    from core.mesh.trimesh import median_edge_length
    from core.quadrangulate.symmetric import CONE_SNAP_EDGES, cones_at_plane

    plane = find_mirror_plane(blob).plane
    edge = 0.5 * median_edge_length(blob.vertices, blob.faces)  # quads half a triangle edge wide
    m = blob.num_faces
    field = FrameField(blob.frames, np.tile([edge, 0.0], (m, 1)), np.tile([0.0, edge], (m, 1)))
    every = np.arange(len(blob.vertices))
    chosen = cones_at_plane(blob, field, plane, every, None, None)
    near = every[np.abs(plane.signed_distance(blob.vertices)) <= CONE_SNAP_EDGES * edge]
    assert len(near) > 0 and np.array_equal(np.sort(chosen), near)
    half = cut_at_plane(blob, plane, also_snap=chosen)
    on_plane = half.source_vertex[np.abs(plane.signed_distance(half.mesh.vertices)) < 1e-12]
    assert set(chosen.tolist()) <= set(on_plane.tolist())


def test_a_plane_in_json_has_no_negative_zeros():
    """A normal component or offset that rounds to zero is written 0.0, so the CLI line and the API header show no "-0"."""
    import json

    plane = MirrorPlane(np.array([-1e-12, 1.0, -0.0]), -3e-11).to_json()
    assert plane == {"normal": [0.0, 1.0, 0.0], "offset": 0.0}
    assert "-0" not in json.dumps(plane) and "-0" not in " ".join(f"{x:.3g}" for x in plane["normal"])


def _uv_sphere() -> TriMesh:
    """A UV sphere (poles on z), mirror-symmetric in z = 0: the plane crosses it along the equator."""
    import trimesh

    sphere = trimesh.creation.uv_sphere(count=[16, 16]).subdivide().subdivide()
    return TriMesh(np.asarray(sphere.vertices), np.asarray(sphere.faces))


def test_a_field_that_crosses_the_plane_at_a_slant_is_solved_again_along_it():
    """The sphere's smoothest field crosses the equator at 40°; mirror-averaged it would sit at 45°, a cross that
    is its own mirror image too but makes the half's rows meet the plane through 3/5 pairs."""
    from core.fields.curvature import MAX_PLANE_OFFSET_DEG, cross_offset_deg, curvature_field, plane_directions

    mesh = _uv_sphere()
    plane = MirrorPlane(np.array([0.0, 0.0, 1.0]), 0.0)
    crossing, along = plane_directions(mesh, mesh.frames, plane)
    assert len(crossing) == 256  # the two rows of triangles along the equator
    assert np.median(cross_offset_deg(curvature_field(mesh).local_u[crossing], along)) > MAX_PLANE_OFFSET_DEG
    mirrored = curvature_field(mesh, mirror=plane)
    assert cross_offset_deg(mirrored.local_u[crossing], along).max() < 2.0
    assert sorted(s["index"] for s in mirrored.singularities) == [0.25] * 8


@pytest.mark.slow
def test_a_sphere_cut_at_its_equator_gets_a_symmetric_layout_without_a_seam_at_the_plane():
    """Eight cones, four around each pole, and no row of 3/5 pairs along the equator (a 45° field there gave 136)."""
    out = run(_uv_sphere(), FieldRequest("curvature"), QuadRequest(symmetry="auto"))
    assert out.report["symmetry"]["enforced"]
    assert out.report["flipped_triangles"] == 0
    irregular = valences(out.quads, len(out.vertices)) != 4
    assert irregular.sum() == 8 and (np.abs(out.vertices[irregular, 2]) > 0.9).all()
    topo = out.quality["topology"]
    assert topo["closed"] and topo["manifold_edges"] and topo["euler_characteristic"] == 2


def test_a_half_whose_quads_cover_a_sliver_gives_way_to_the_whole_mesh(blob, keep_two_quads):
    keep_two_quads(calls=1)  # the half's first attempt
    out = run(blob, FieldRequest("curvature"), QuadRequest(target_faces=800, symmetry="auto"))
    assert not out.report["symmetry"]["enforced"] and "covers only" in out.report["symmetry"]["reason"]
    assert 600 <= len(out.quads) <= 1000 and out.quality["topology"]["closed"]
