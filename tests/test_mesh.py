"""core.mesh: loading every format, validation errors, repairs, reference frames."""

import io

import numpy as np
import pytest
import trimesh
from meshes import BASE_OBJ, sphere, torus

from core.mesh import MeshError, face_frames, load, validate


def _export(fmt: str) -> bytes:
    V, F = sphere(2)
    return trimesh.Trimesh(V, F, process=False).export(file_type=fmt)


@pytest.mark.parametrize("fmt", ["obj", "ply", "stl", "off", "glb"])
def test_every_format_loads_the_same_closed_mesh(fmt):
    data = _export(fmt)
    mesh = load(data if isinstance(data, bytes) else data.encode(), fmt)
    V, F = sphere(2)
    assert mesh.num_faces == len(F)
    assert len(mesh.vertices) == len(V)  # STL's split corners are merged back
    assert trimesh.Trimesh(mesh.vertices, mesh.faces).is_watertight


def test_a_draco_compressed_glb_loads_the_same_surface():
    """Blender and web tools export GLB with Draco geometry compression (KHR_draco_mesh_compression)."""
    import json
    import struct

    V, F = sphere(2)
    data = trimesh.Trimesh(V, F, process=False).export(file_type="glb", extension_draco=True)
    (length,) = struct.unpack_from("<I", data, 12)
    assert json.loads(data[20:20 + length])["extensionsRequired"] == ["KHR_draco_mesh_compression"]
    mesh = load(data, "glb")
    assert mesh.num_faces == len(F) and len(mesh.vertices) == len(V)
    assert trimesh.Trimesh(mesh.vertices, mesh.faces).is_watertight
    assert np.abs(np.linalg.norm(mesh.vertices, axis=1) - 1.0).max() < 1e-3  # on the unit sphere, to Draco's quantization


def test_obj_polygons_are_triangulated(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6 3\n")
    mesh = load(path)
    assert mesh.num_faces == 4


@pytest.mark.usefixtures("makehuman_body")
def test_body_group_loads_from_path():
    mesh = load(BASE_OBJ)
    assert mesh.num_faces > 2 * 13378


@pytest.mark.parametrize(
    "data, fmt, code",
    [
        (b"", "obj", "empty_file"),
        (b"   \n", "ply", "empty_file"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "obj", "no_faces"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "obj", "bad_index"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999999\n", "obj", "bad_index"),  # beyond int64
        (b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "obj", "non_finite"),
        (b"v 0 0 inf\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "obj", "non_finite"),
        (b"v 0 0 zero\n", "obj", "unparsable"),
        (bytes(range(256)) * 8, "ply", "unparsable"),
        (bytes(range(256)) * 8, "glb", "unparsable"),
        (b"v 0 0 0\n", "xyz", "unsupported_format"),
    ],
)
def test_bad_input_gives_its_named_error(data, fmt, code):
    with pytest.raises(MeshError) as err:
        load(data, fmt)
    assert err.value.code == code
    assert err.value.detail.endswith(".")


def _polygon_obj(points: np.ndarray, corners: list[int]) -> bytes:
    return ("".join(f"v {x} {y} {z}\n" for x, y, z in points) + "f " + " ".join(str(i + 1) for i in corners) + "\n").encode()


def _shoelace(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


@pytest.mark.parametrize("shape", ["star", "L from a reflex corner", "L", "square"])
def test_a_polygon_becomes_triangles_that_cover_it_once(shape):
    if shape == "star":
        angle = np.arange(16) * np.pi / 8
        radius = np.where(np.arange(16) % 2 == 0, 1.0, 0.3)
        points = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(16)], axis=1)
        corners = list(range(16))
    elif shape.startswith("L"):
        points = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], float)
        corners = [1, 2, 3, 4, 5, 0] if "reflex" in shape else list(range(6))  # a fan from (2, 0) folds
    else:
        points, corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), [0, 1, 2, 3]
    mesh = load(_polygon_obj(points, corners), "obj")
    assert mesh.num_faces == len(corners) - 2
    assert (mesh.frames.n[:, 2] > 0).all()  # every triangle faces the polygon's way: none folded over
    assert mesh.frames.area.sum() == pytest.approx(_shoelace(points[corners]))  # and together they cover it once


def test_a_convex_polygon_keeps_its_fan(tmp_path):
    from core.mesh.polygon_triangles import polygon_triangles

    points = np.array([[0, 0, 0], [1, 0, 0.1], [1.2, 1, 0], [0.1, 1.1, 0.1], [-0.3, 0.5, 0]], float)
    np.testing.assert_array_equal(polygon_triangles([[0, 1, 2, 3, 4]], points), [[0, 1, 2], [0, 2, 3], [0, 3, 4]])


def test_a_byte_order_mark_does_not_hide_the_first_line():
    V, F = sphere(2)
    text = "".join(f"v {x} {y} {z}\n" for x, y, z in V) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F)
    mesh = load("\ufeff".encode() + text.encode(), "obj")
    assert mesh.num_faces == len(F) and len(mesh.vertices) == len(V)


@pytest.mark.parametrize("offset", [0.0, 1e9])
def test_a_mesh_far_from_the_origin_is_judged_by_its_own_size(offset):
    V, F = torus()
    mesh = validate(V + offset, F)
    assert mesh.num_faces == len(F) and len(mesh.vertices) == len(V)  # nothing merged, nothing dropped as degenerate


def test_a_folder_is_not_a_mesh_file(tmp_path):
    with pytest.raises(MeshError, match="is a folder") as err:
        load(tmp_path)
    assert err.value.code == "not_found"


def test_non_manifold_edges_are_counted():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(MeshError) as err:
        validate(V, F)
    assert err.value.code == "non_manifold"
    assert "1 non-manifold edge" in err.value.detail


def test_face_limit():
    V, F = sphere(2)
    with pytest.raises(MeshError) as err:
        validate(V, F, max_faces=100)
    assert err.value.code == "too_many_faces" and "320" in err.value.detail


def test_few_zero_area_faces_are_removed_and_reported():
    V, F = torus(24, 12)
    V = np.concatenate([V, [[9.0, 9.0, 9.0]]])
    F = np.concatenate([F, [[0, 1, 0]]])  # one collapsed face
    mesh = validate(V, F)
    assert mesh.report["removed_degenerate_faces"] == 1
    assert mesh.num_faces == len(F) - 1
    assert mesh.report["removed_unreferenced_vertices"] == 1


def test_many_zero_area_faces_are_refused():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [1, 2, 3], [0, 2, 3], [0, 1, 4]])
    with pytest.raises(MeshError) as err:
        validate(V, F)
    assert err.value.code == "degenerate"


def test_inconsistent_winding_is_repaired():
    V, F = sphere(2)
    F = F.copy()
    F[::7] = F[::7][:, ::-1]
    mesh = validate(V, F)
    assert mesh.report["reoriented_faces"] == len(F[::7])
    assert trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_winding_consistent


def test_face_frames_are_orthonormal_and_follow_the_convention():
    V, F = torus(24, 12)
    fr = face_frames(V, F)
    e = V[F[:, 1]] - V[F[:, 0]]
    assert np.allclose(fr.x, e / np.linalg.norm(e, axis=1)[:, None])
    assert np.allclose(fr.y, np.cross(fr.n, fr.x))
    for a, b in [(fr.x, fr.y), (fr.x, fr.n), (fr.y, fr.n)]:
        assert np.allclose((a * b).sum(1), 0, atol=1e-12)
    assert np.allclose(fr.p, V[F].mean(1))
    local = np.random.default_rng(0).normal(size=(len(F), 2))
    assert np.allclose(fr.to_local(fr.to_world(local)), local)


def test_unique_pairs_matches_numpy_unique_rows():
    from core.mesh import unique_pairs

    pairs = np.random.default_rng(0).integers(0, 50, size=(2000, 2))
    rows, inverse, counts = np.unique(pairs, axis=0, return_inverse=True, return_counts=True)
    fast_rows, fast_inverse, fast_counts = unique_pairs(pairs, return_inverse=True, return_counts=True)
    assert np.array_equal(rows, fast_rows) and np.array_equal(counts, fast_counts)
    assert np.array_equal(inverse.reshape(-1), fast_inverse)
    assert np.array_equal(unique_pairs(pairs), rows)
    assert unique_pairs(np.zeros((0, 2), np.int64)).shape == (0, 2)


def test_the_sniffed_face_count_does_not_depend_on_chunk_boundaries(monkeypatch):
    from core.mesh.sniff import ByteSource, sniff

    data = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 1000 + b"f\t1 2 3\n" * 7
    expected = sniff(data, "obj").min_faces
    assert expected == 1007
    for chunk in (3, 5, 8, 64, 1 << 20):  # boundaries fall inside and between the patterns
        monkeypatch.setattr(ByteSource, "CHUNK", chunk)
        assert sniff(data, "obj").min_faces == expected
        assert sniff(io.BytesIO(data), "obj").min_faces == expected  # a file, read in chunks


def test_midpoint_subdivision_keeps_the_surface_and_its_orientation():
    from core.mesh.refine import midpoint_subdivide

    box = trimesh.creation.box((1.0, 0.6, 0.3))
    V, F, parent = midpoint_subdivide(box.vertices, box.faces)
    split = trimesh.Trimesh(V, F, process=False)
    assert len(F) == 4 * len(box.faces) and len(V) == len(box.vertices) + len(box.edges_unique)
    assert split.is_watertight and split.is_winding_consistent and np.isclose(split.volume, box.volume)
    np.testing.assert_array_equal(parent, np.repeat(np.arange(len(box.faces)), 4))
    # each child lies in its parent's plane, with its normal
    np.testing.assert_allclose(split.face_normals, box.face_normals[parent], atol=1e-12)
