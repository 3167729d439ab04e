"""training.grow: a wider head started from a checkpoint computes the checkpoint's function."""
import pytest
import torch
from meshes import torus

from core.learned.config import named_config
from core.learned.network import FrameFieldNet, prepare
from training.grow import load_grown


def _net(**overrides) -> FrameFieldNet:
    return FrameFieldNet(named_config("small", local_frame=True, **overrides))


def test_a_grown_head_gives_the_same_output_and_can_learn():
    torch.manual_seed(0)
    old = _net()
    grown = _net(head_widths=(320, 200))
    load_grown(grown, old.state_dict())
    mesh = prepare(*torus(24, 12))
    with torch.no_grad():
        assert torch.allclose(grown(mesh), old(mesh), atol=1e-6)
    # the new units are live: the weights out of them get a gradient
    grown(mesh).square().sum().backward()
    assert grown.head[2].weight.grad[:, 256:].abs().sum() > 0


def test_only_the_head_may_grow_and_never_shrink():
    old = _net()
    with pytest.raises(ValueError, match="only the head may grow"):
        load_grown(_net(head_widths=(128, 64)), old.state_dict())
    with pytest.raises(ValueError, match="only the head may grow"):
        load_grown(_net(triangle_width=160), old.state_dict())
    with pytest.raises(ValueError, match="does not match"):
        load_grown(_net(head_widths=(256, 128, 64)), old.state_dict())
