"""The network's self-agreement under small turns, and method=auto's use of it."""
import numpy as np
import pytest
from meshes import MAKEHUMAN, body_quads

from core.learned.self_agreement import MAX_SELF_DISAGREEMENT_DEG, TURN_DEG, self_disagreement
from core.mesh import TriMesh, validate
from core.mesh.quadmesh import triangulate_quads


def _faces_and_vertices(seed: int = 0):
    rng = np.random.default_rng(seed)
    V = rng.normal(size=(40, 3))
    F = np.stack([rng.permutation(40)[:3] for _ in range(60)])
    return V, F


def test_frames_that_turn_with_the_mesh_agree_and_fixed_ones_do_not():
    V, F = _faces_and_vertices()
    edges = lambda W: (W[F[:, 1]] - W[F[:, 0]], W[F[:, 2]] - W[F[:, 0]])  # noqa: E731
    u, v = edges(V)
    assert self_disagreement(edges, V, u, v) < 1e-6  # a prediction that turns with its input: no disagreement
    fixed = lambda W: (np.tile([1.0, 0.0, 0.0], (len(F), 1)), np.tile([0.0, 1.0, 0.0], (len(F), 1)))  # noqa: E731
    moved = self_disagreement(fixed, V, *fixed(V))
    # world-fixed frames, seen from the turned mesh, are off by the turn about an axis in their plane or across it
    assert 0.25 * TURN_DEG < moved <= TURN_DEG + 1e-9


@pytest.mark.slow
def test_auto_keeps_the_network_on_a_standing_body_and_uses_curvature_on_a_split_leap(makehuman_body, monkeypatch):
    import core.learned.infer
    from core.pipeline import FieldRequest, compute_field
    from training.dataset import SampleSpec, make_sample
    from training.makehuman import load_model

    V, Q = body_quads()
    standing = compute_field(validate(V, triangulate_quads(Q)), FieldRequest("auto"), singularities=False)
    assert standing.provenance["method"] == "learned"
    assert 0.0 < standing.provenance["self_disagreement_deg"] <= MAX_SELF_DISAGREEMENT_DEG

    spec = SampleSpec("val", "val-s0001", 1, 0)  # a val body in benchmark.bvh's split leap (its orientation votes agree)
    sample = make_sample(load_model(str(MAKEHUMAN)), spec, 8000)
    assert str(sample["pose_source"]) == "bvh:poses/benchmark.bvh"
    leap = TriMesh(np.asarray(sample["tri_vertices"], np.float64), np.asarray(sample["tri_faces"], np.int64))
    axes = {"up": [0.0, 1.0, 0.0], "forward": [0.0, 0.0, 1.0]}
    finished = []
    finish = core.learned.infer.finish_field
    monkeypatch.setattr(core.learned.infer, "finish_field", lambda *a, **k: finished.append(1) or finish(*a, **k))
    auto = compute_field(leap, FieldRequest("auto", **axes), singularities=False)
    assert not finished  # auto decided on the raw frames and did not finish the learned field it does not use
    assert auto.provenance["method"] == "curvature" and auto.provenance["requested"] == "auto"
    assert auto.provenance["self_disagreement_deg"] > MAX_SELF_DISAGREEMENT_DEG
    assert "network is unsure" in auto.provenance["fallback"]
    forced = compute_field(leap, FieldRequest("learned", **axes), singularities=False)
    assert finished == [1]
    assert forced.provenance["method"] == "learned" and "self_disagreement_deg" not in forced.provenance


def test_the_fallback_sentence_names_the_numbers_in_plain_ascii():
    from core.pipeline import _unsure_network

    assert _unsure_network(MAX_SELF_DISAGREEMENT_DEG) is None
    sentence = _unsure_network(3.5)
    assert "3.50 degrees" in sentence and f"above {MAX_SELF_DISAGREEMENT_DEG:g}" in sentence
    sentence.encode("ascii")  # it also travels as the X-Quadfield-Fallback header


def test_auto_uses_curvature_where_the_network_resolution_cannot_be_reached():
    from meshes import sphere

    from core.mesh import MeshError
    from core.pipeline import FieldRequest, compute_field

    V, F = sphere(2)
    needle = validate(V * [1e4, 1.0, 1.0], F)
    auto = compute_field(needle, FieldRequest("auto"), singularities=False)
    assert auto.provenance["method"] == "curvature" and "needle" in auto.provenance["fallback"]
    auto.provenance["fallback"].encode("ascii")
    with pytest.raises(MeshError) as err:
        compute_field(needle, FieldRequest("learned"), singularities=False)
    assert err.value.code == "resample_failed"
