"""The shipped network gives bit-identical frames with one torch thread or two.

The worker pool gives a job that runs alone on an idle machine every core for torch
(service.pool.job_threads); this is what keeps its quad meshes those of one thread.
"""
import numpy as np
import pytest
import torch
from meshes import sphere

from core.learned.infer import DEFAULT_CHECKPOINT, load_checkpoint, predict, resample_for_network
from core.mesh import validate


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="the shipped checkpoint is not installed")
def test_predict_is_the_same_with_two_threads():
    model, _ = load_checkpoint(DEFAULT_CHECKPOINT)
    mesh = validate(*sphere(4))
    V, F = resample_for_network(mesh, model.config.target_faces)
    before = torch.get_num_threads()
    try:
        frames = []
        for threads in (1, 2):
            torch.set_num_threads(threads)
            frames.append(predict(model, V, F))
    finally:
        torch.set_num_threads(before)
    (u1, v1), (u2, v2) = frames
    assert np.array_equal(u1, u2) and np.array_equal(v1, v2)
