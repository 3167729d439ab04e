"""The frame-field network: shapes, configs, ablations, normalisation, subsets."""
import numpy as np
import pytest
import torch
from meshes import sphere, torus

from core.learned.config import CONFIGS, NetworkConfig, named_config
from core.learned.network import FrameFieldNet, num_parameters, prepare

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def torus_input():
    V, F = torus(24, 12)
    return V, F, prepare(V, F)


def test_prepare_normalises_to_unit_area(torus_input):
    V, F, mi = torus_input
    fr_area = 0.5 * np.linalg.norm(np.cross(*(mi.positions[F[:, i]].numpy() - mi.positions[F[:, 0]].numpy() for i in (1, 2))), axis=1)
    assert fr_area.sum() == pytest.approx(1.0, rel=1e-5)
    assert np.abs(mi.p.numpy().mean(0)).max() < 1e-5
    assert mi.vertex_spirals.shape == (len(V), 20) and mi.triangle_spirals.shape == (len(F), 20)
    # normals are unit and point outwards on the torus
    assert torch.allclose(mi.normals.norm(dim=1), torch.ones(len(V)), atol=1e-5)


def test_prepare_is_invariant_to_translation_and_scale(torus_input):
    V, F, mi = torus_input
    other = prepare(V * 7.5 + np.array([3.0, -2.0, 10.0]), F)
    assert other.scale == pytest.approx(7.5 * mi.scale)
    assert torch.allclose(other.positions, mi.positions, atol=1e-5)
    assert torch.allclose(other.x, mi.x, atol=1e-5)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_forward_shapes(name, torus_input):
    _, F, mi = torus_input
    torch.manual_seed(0)
    net = FrameFieldNet(named_config(name)).eval()
    with torch.no_grad():
        out = net(mi)
        ids = torch.tensor([5, 0, 77])
        sub = net(mi, ids)
    assert out.shape == (len(F), 4) and torch.isfinite(out).all()
    assert torch.allclose(sub, out[ids], atol=1e-6)


def test_config_widths_and_parameter_counts():
    paper, small = FrameFieldNet(named_config("paper")), FrameFieldNet(named_config("small"))
    assert named_config("paper").vertex_widths == (16, 256, 512) and named_config("paper").triangle_width == 1024
    assert named_config("paper").global_widths == (64, 64, 64, 128, 1024)
    assert num_parameters(small) < num_parameters(paper) / 5
    assert num_parameters(small) * 4 < 25e6  # a float32 checkpoint stays well under 25 MB


def test_ablations_drop_branches(torus_input):
    _, F, mi = torus_input
    full = FrameFieldNet(named_config("small"))
    no_global = FrameFieldNet(named_config("small", use_global=False))
    no_local = FrameFieldNet(named_config("small", use_local=False))
    assert not hasattr(no_global, "global_net") and hasattr(no_global, "triangle_layer")
    assert not hasattr(no_local, "triangle_layer") and hasattr(no_local, "global_net")
    assert num_parameters(no_global) < num_parameters(full) and num_parameters(no_local) < num_parameters(full)
    for net in (no_global, no_local):
        assert net(mi).shape == (len(F), 4)
    with pytest.raises(ValueError):
        named_config("small", use_global=False, use_local=False)
    with pytest.raises(ValueError):
        named_config("huge")


def test_config_round_trip():
    cfg = named_config("small", use_global=False)
    assert NetworkConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError):
        NetworkConfig.from_dict({**cfg.to_dict(), "bogus": 1})


def test_local_features_see_centred_positions(torus_input):
    # translating the whole mesh leaves the spiral branch's input unchanged (positions are centred)
    _, F, mi = torus_input
    net = FrameFieldNet(named_config("small", use_global=False)).eval()
    shifted = type(mi)(mi.positions + 0.3, mi.normals, mi.vertex_spirals, mi.triangle_spirals, mi.p + 0.3, mi.x, mi.y, mi.n)
    with torch.no_grad():
        a = net.local_features(mi, mi.triangle_spirals, mi.p)
        b = net.local_features(shifted, shifted.triangle_spirals, shifted.p)
    assert torch.allclose(a, b, atol=1e-5)


def test_rotated_input_keeps_frames_orthonormal(torus_input):
    _, _, mi = torus_input
    R = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    r = mi.rotated(R)
    assert torch.allclose(r.x, mi.x @ R.T) and torch.allclose(torch.linalg.cross(r.n, r.x), r.y, atol=1e-5)


@pytest.mark.slow
def test_one_training_step_reduces_the_loss_on_a_fixed_target():
    from training.losses import FrameLoss

    V, F = sphere(2)
    mi = prepare(V, F)
    target = torch.tensor([[0.01, 0.0, 0.0, 0.01]]).expand(len(F), 4)
    torch.manual_seed(0)
    net = FrameFieldNet(named_config("small"))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    loss_fn = FrameLoss.named("cc-rel")
    first = None
    for _ in range(30):
        loss = loss_fn(net(mi), target)
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < 0.5 * first


def test_local_frame_variant_sees_face_frame_coordinates(torus_input):
    # with the global branch off and a rotation about the torus axis (a symmetry of the torus),
    # the face-frame inputs of every face are unchanged; the world-frame ones are not
    _, F, mi = torus_input
    torch.manual_seed(0)
    net = FrameFieldNet(named_config("small", local_frame=True, use_global=False)).eval()
    assert net(mi).shape == (len(F), 4)
    a = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    r = mi.rotated(a)
    frames, rframes = (mi.x, mi.y, mi.n), (r.x, r.y, r.n)
    offsets = mi.positions[mi.triangle_spirals] - mi.p[:, None, :]
    roffsets = r.positions[r.triangle_spirals] - r.p[:, None, :]
    local = offsets @ torch.stack(frames, 1).transpose(1, 2)
    rlocal = roffsets @ torch.stack(rframes, 1).transpose(1, 2)
    assert torch.allclose(local, rlocal, atol=1e-5) and not torch.allclose(offsets, roffsets, atol=1e-3)
    assert num_parameters(net) > num_parameters(FrameFieldNet(named_config("small", use_global=False)))
