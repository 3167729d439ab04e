"""The network's configuration: widths and switches of :class:`core.learned.network.FrameFieldNet`.

Kept apart from the network so that the command line can list the named configurations
without importing torch.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

#: vertices per spiral sequence (core.learned.spirals), the paper's k
DEFAULT_LENGTH = 20


@dataclass(frozen=True)
class NetworkConfig:
    """Widths and switches of :class:`FrameFieldNet` (stored in checkpoints)."""

    spiral_length: int = DEFAULT_LENGTH
    #: vertex spirals start at the neighbour most along this direction (None: storage order)
    spiral_reference: tuple[float, ...] | None = None
    vertex_widths: tuple[int, ...] = (16, 32, 64)
    triangle_width: int = 128
    global_widths: tuple[int, ...] = (32, 32, 64, 64, 128)
    head_widths: tuple[int, ...] = (256, 128)
    use_global: bool = True
    use_local: bool = True
    #: spiral-centred positions are multiplied by this (unit-area mesh: edges ~0.017 at 8000 faces -> ~1)
    local_position_scale: float = 50.0
    #: network outputs are multiples of this length (unit-area mesh units); GT edges are ~0.008
    size_unit: float = 0.01
    #: predict 3D vectors and project them into the face frame (else predict local 2D directly)
    predict_world: bool = True
    #: the triangle spiral layer also reads offsets and normals in the face's own (x, y, n) frame,
    #: and the head adds a direct local 2×2 output: a pose-independent path to the local answer
    local_frame: bool = False
    #: the face count meshes are resampled to before inference (the training resolution)
    target_faces: int = 8000

    def __post_init__(self):
        if not (self.use_global or self.use_local):
            raise ValueError("at least one of the global and local branches must be enabled")
        if len(self.global_widths) != 5 or len(self.vertex_widths) != 3:
            raise ValueError("the network has five global layers and three vertex spiral layers")

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, obj: dict) -> NetworkConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(obj) - names
        if unknown:
            raise ValueError(f"unknown network config keys: {sorted(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in obj.items()})


#: MakeHuman bodies are y-up: spirals start at the neighbour most "up" the surface
UP = (0.0, 1.0, 0.0)

CONFIGS: dict[str, NetworkConfig] = {
    # the paper's widths, for a GPU
    "paper": NetworkConfig(vertex_widths=(16, 256, 512), triangle_width=1024, global_widths=(64, 64, 64, 128, 1024),
                           head_widths=(512, 256), spiral_reference=UP),
    # the CPU calibration widths (1.1M parameters, ~3x slower per step than small)
    "medium": NetworkConfig(vertex_widths=(16, 64, 128), triangle_width=256, global_widths=(32, 64, 64, 128, 256),
                            spiral_reference=UP),
    # trains on two CPU cores
    "small": NetworkConfig(spiral_reference=UP),
}


def named_config(name: str, **overrides) -> NetworkConfig:
    """A named configuration with optional overrides (e.g. use_global=False for the ablation)."""
    if name not in CONFIGS:
        raise ValueError(f"unknown network config '{name}'; choose one of {sorted(CONFIGS)}")
    return NetworkConfig(**{**asdict(CONFIGS[name]), **overrides})
