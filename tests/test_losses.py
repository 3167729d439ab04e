"""Losses on hand-made vectors: symmetries, known values, orderings, batch mean."""
import math

import pytest
import torch

from training.losses import FrameLoss, absolute_size, complex_cosine, relative_size, von_mises


def rot(a: torch.Tensor, angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.stack([c * a[..., 0] - s * a[..., 1], s * a[..., 0] + c * a[..., 1]], -1)


Y = torch.tensor([[1.0, 0.0], [0.3, -2.0], [-1.5, 0.7]], dtype=torch.float64)


@pytest.mark.parametrize("loss", [von_mises, complex_cosine])
def test_direction_losses_have_pi_symmetry(loss):
    assert torch.allclose(loss(Y, Y), torch.zeros(3, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(loss(rot(Y, math.pi), Y), torch.zeros(3, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(loss(-Y, Y), torch.zeros(3, dtype=torch.float64), atol=1e-12)
    # direction only: the length does not matter
    assert torch.allclose(loss(3.0 * Y, Y), torch.zeros(3, dtype=torch.float64), atol=1e-12)


def test_known_values_at_right_angles():
    q = rot(Y, math.pi / 2)
    for kappa in (0.5, 1.0, 4.0):
        assert torch.allclose(von_mises(q, Y, kappa), torch.full((3,), 1 - math.exp(-2 * kappa), dtype=torch.float64))
    assert torch.allclose(complex_cosine(q, Y), torch.full((3,), 2.0, dtype=torch.float64))
    # 45°: cos 2θ = 0
    h = rot(Y, math.pi / 4)
    assert torch.allclose(complex_cosine(h, Y), torch.ones(3, dtype=torch.float64))
    assert torch.allclose(von_mises(h, Y, 2.0), torch.full((3,), 1 - math.exp(-2.0), dtype=torch.float64))


def test_direction_losses_grow_with_angle_up_to_90_degrees():
    angles = torch.linspace(0, math.pi / 2, 10).tolist()
    for loss in (von_mises, complex_cosine):
        values = [float(loss(rot(Y[:1], a), Y[:1])) for a in angles]
        assert all(b > a for a, b in zip(values, values[1:]))


def test_size_losses():
    assert torch.allclose(absolute_size(2 * Y, Y), Y.norm(dim=1))
    assert torch.allclose(relative_size(2 * Y, Y), torch.ones(3, dtype=torch.float64))
    assert torch.allclose(relative_size(0.5 * Y, Y), torch.full((3,), 0.5, dtype=torch.float64))
    # size ignores direction
    assert torch.allclose(relative_size(rot(Y, 1.0), Y), torch.zeros(3, dtype=torch.float64), atol=1e-12)


def frames(u, v):
    return torch.cat([u, v], 1)


@pytest.mark.parametrize("name", ["vm-rel", "vm-abs", "cc-rel", "cc-abs"])
def test_frame_loss_is_symmetric_under_frame_symmetries(name):
    u = torch.tensor([[1.0, 0.2], [0.1, 1.0]], dtype=torch.float64)
    v = rot(u, 1.2) * 0.7
    gt = frames(u, v)
    loss = FrameLoss.named(name)
    for pred in (gt, frames(-u, v), frames(u, -v), frames(v, u), frames(-v, u)):
        assert float(loss(pred, gt)) == pytest.approx(0.0, abs=1e-12)
    # a quarter turn of the frame (u -> v, v -> -u) is a symmetry too
    assert float(loss(frames(v, -u), gt)) == pytest.approx(0.0, abs=1e-12)


def test_min_over_orderings_and_batch_mean():
    loss = FrameLoss.named("cc-rel")
    u = torch.tensor([[1.0, 0.0]], dtype=torch.float64)
    v = torch.tensor([[0.0, 2.0]], dtype=torch.float64)
    gt = frames(u, v)
    # u right, v twice too long: cc 0 + rel 1 in ordering (u,v); swap gives 2+2 + sizes
    pred = frames(u, 2 * v)
    assert float(loss(pred, gt)) == pytest.approx(1.0)
    both = torch.cat([pred, gt])
    assert float(loss(both, torch.cat([gt, gt]))) == pytest.approx(0.5)
    per = loss.per_face(both, torch.cat([gt, gt]))
    assert per.tolist() == pytest.approx([1.0, 0.0])


def test_size_weight_and_unknown_name():
    u = torch.tensor([[1.0, 0.0]], dtype=torch.float64)
    gt = frames(u, rot(u, math.pi / 2))
    pred = frames(2 * u, rot(u, math.pi / 2))
    assert float(FrameLoss.named("vm-rel", size_weight=0.25)(pred, gt)) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        FrameLoss.named("l2")


def test_gradients_are_finite_for_tiny_vectors():
    pred = torch.tensor([[1e-20, 0.0, 0.0, 1e-20]], dtype=torch.float64, requires_grad=True)
    gt = torch.tensor([[1.0, 0.0, 0.0, 1.0]], dtype=torch.float64)
    FrameLoss.named("vm-rel")(pred, gt).backward()
    assert torch.isfinite(pred.grad).all()
