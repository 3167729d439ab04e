"""Shapes users bring besides bodies (CAD solids as exporters write them, revolved parts, thin plates, spheres,
open and non-orientable surfaces), through the command line's defaults (curvature field, symmetry auto): each row states
its outcome, a valid quad mesh within bounds or a named error code."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import trimesh
from meshes import l_prism

from core.errors import MeshError
from core.mesh import validate
from core.pipeline import FieldRequest, QuadRequest, run


def _prism(outline: np.ndarray, height: float, centre: bool = False) -> trimesh.Trimesh:
    """A polygon extruded by ``height``: its cap a fan from vertex 0 (convex outlines) or from an added centre
    (star-shaped ones), as CAD exporters write coarse solids."""
    outline = np.asarray(outline, float)
    n = len(outline)
    if centre:
        points = np.vstack([outline, outline.mean(axis=0)])
        cap = np.array([(i, (i + 1) % n, n) for i in range(n)])
    else:
        points = outline
        cap = np.array([(0, i, i + 1) for i in range(1, n - 1)])
    return trimesh.creation.extrude_triangulation(points, cap, height)


def _star(points: int = 5) -> np.ndarray:
    angle = np.linspace(0, 2 * np.pi, 2 * points, endpoint=False) + np.pi / 2
    radius = np.where(np.arange(2 * points) % 2 == 0, 1.0, 0.45)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


def _mobius(around: int = 96, across: int = 8) -> trimesh.Trimesh:
    u = np.linspace(0, 2 * np.pi, around, endpoint=False)
    t = np.linspace(-0.3, 0.3, across)
    U, T = np.meshgrid(u, t, indexing="ij")
    V = np.stack([(1 + T * np.cos(U / 2)) * np.cos(U), (1 + T * np.cos(U / 2)) * np.sin(U), T * np.sin(U / 2)], -1).reshape(-1, 3)
    idx = lambda i, j: i * across + j  # noqa: E731
    faces = []
    for i in range(around):
        for j in range(across - 1):
            a, b = idx(i, j), idx(i, j + 1)
            # the strip closes with a half twist: row `around` is row 0 read backwards
            c, d = (idx(i + 1, j + 1), idx(i + 1, j)) if i + 1 < around else (idx(0, across - 2 - j), idx(0, across - 1 - j))
            faces += [(a, d, c), (a, c, b)]
    return trimesh.Trimesh(V, np.array(faces), process=False)


def _two_spheres() -> trimesh.Trimesh:
    second = trimesh.creation.icosphere(subdivisions=2)
    second.apply_translation((3.0, 0.0, 0.0))
    return trimesh.util.concatenate([trimesh.creation.icosphere(subdivisions=2), second])


@dataclass
class Expected:
    """A valid quad mesh: quads within ``quads`` (low, high), at most ``hausdorff`` (two-sided, share of the
    diagonal) from the input, ``irregular`` irregular vertices and ``flipped`` folded triangles at most, made on the
    input split ``refined`` times (core.pipeline's retry on a coarse mesh); or ``error``."""

    quads: tuple[int, int] = (0, 0)
    hausdorff: float = 0.01
    irregular: int = 10**9
    flipped: int = 0
    refined: int = 0
    components: int = 1
    closed: bool = True
    error: str | None = None


CASES: dict[str, tuple] = {
    # each crease one edge from corner to corner: they are iso-lines, the quads are the box
    "box-12-triangles": (lambda: trimesh.creation.box((1.0, 1.0, 1.0)), Expected((60, 110), 0.005, 8)),
    "L-prism-20-triangles": (lambda: trimesh.Trimesh(*l_prism(), process=False), Expected((70, 140), 0.06)),  # its diagonal plane cuts the cap's creases at 45°
    # its fan from the centre folds a tenth of the map's triangles: split once
    "star-prism": (lambda: _prism(_star(), 0.5, centre=True), Expected((100, 250), 0.04, refined=1)),
    # the rim between two creases is 0.02 wide, the quads about 0.13: one row across, not a fold
    "disc-100-to-1": (lambda: trimesh.creation.cylinder(radius=1.0, height=0.02, sections=64), Expected((600, 850), 0.03, 8)),
    # its side is one band of long triangles: the default size is capped to eight quads around the tube
    "capsule-50-to-1": (lambda: trimesh.creation.capsule(height=49.0, radius=0.5, count=[32, 32]), Expected((1200, 2000), 0.005, 8)),
    "thin-torus": (lambda: trimesh.creation.torus(1.0, 0.08, major_sections=96, minor_sections=12), Expected((1200, 1800), 0.01, 0)),
    "two-spheres": (_two_spheres, Expected((250, 350), 0.02, components=2)),
    "annulus": (lambda: trimesh.creation.annulus(r_min=0.6, r_max=1.0, height=0.3, sections=48), Expected((1200, 1700), 0.01, 0)),
    # a cone tessellated as two fans of 128 long triangles: its apex's pole has no ring of vertices to split onto, so
    # the map fails and the mesh is split 4-to-1 once (report["refined"]); a few triangles fold at the apex
    "cone-128-fans": (lambda: trimesh.creation.cone(radius=0.5, height=1.5, sections=128), Expected((450, 800), 0.03, flipped=12, refined=1)),
    "mobius-strip": (_mobius, Expected(error="non_orientable")),
}


@pytest.mark.parametrize("name", list(CASES))
def test_shape_gives_its_stated_outcome(name):
    from core.quality.report import hausdorff

    build, expected = CASES[name]
    shape = build()
    if expected.error:
        with pytest.raises(MeshError) as err:
            run(validate(np.asarray(shape.vertices), np.asarray(shape.faces)), FieldRequest("curvature"), QuadRequest(symmetry="auto"))
        assert err.value.code == expected.error and err.value.detail
        return
    mesh = validate(np.asarray(shape.vertices), np.asarray(shape.faces))
    out = run(mesh, FieldRequest("curvature"), QuadRequest(symmetry="auto"))
    assert expected.quads[0] <= len(out.quads) <= expected.quads[1]
    assert out.report["flipped_triangles"] <= expected.flipped
    assert out.report.get("refined", {}).get("levels", 0) == expected.refined
    assert out.field.num_faces == mesh.num_faces
    topology = out.quality["topology"]
    assert topology["manifold_edges"] and topology["consistently_oriented"]
    assert topology["closed"] == expected.closed and topology["components"] == expected.components
    assert sum(out.report["irregular_vertices"].values()) <= expected.irregular
    assert hausdorff(mesh.vertices, mesh.faces, out.vertices, out.quads)["two_sided"] <= expected.hausdorff


def test_a_mesh_the_map_always_fails_on_is_split_at_most_refine_levels_times(monkeypatch):
    """The retry on the split mesh does not retry again inside itself: one try on the input, then one per level,
    each on a mesh four times finer, then the first failure."""
    import core.pipeline as pipeline

    tried: list[int] = []

    def failing(mesh, ff, request, symmetry, unmirrored):
        tried.append(mesh.num_faces)
        raise MeshError("parametrization_failed", f"failed on {mesh.num_faces} triangles")

    monkeypatch.setattr(pipeline, "_quadrangulate", failing)
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    with pytest.raises(MeshError) as err:
        run(validate(np.asarray(box.vertices), np.asarray(box.faces)), FieldRequest("curvature"), QuadRequest())
    assert tried == [12 * 4**level for level in range(pipeline.REFINE_LEVELS + 1)]
    assert err.value.detail == "failed on 12 triangles"
