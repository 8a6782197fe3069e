"""The paper's high-level student: voxel encoder, GRU belief encoder, belief decoder, MLP head.

Miki et al., "Learning to walk in confined spaces using 3D representation", section "High-level
student policy training": a three-layer voxel encoder of 3D convolutions with LayerNorm and ELU
compresses the 32 x 32 x 32 occupancy grid (0.08 m) into a latent; the flattened latent and the
proprioception go into a two-layer GRU belief encoder with hidden size 128; a belief decoder
reconstructs privileged information (here: the teacher's spherical ray scan, 128 rays) from the
belief state as an auxiliary loss; an MLP head outputs the 6D command.

Inputs are normalised inside the network (fixed per-term shifts and scales from the terms' physical
ranges, :func:`proprio_normaliser`; the last command, terms 13-18, is masked out) and the command is produced in
normalised units and mapped to the robot's ranges by fixed buffers, so the exported ONNX file is
self-contained. :meth:`Student.step` is the exported graph, under terraingen's ONNX contract
(README "ONNX policies"): inputs ``voxels`` [1, 1, 32, 32, 32], ``proprio`` [1, 19], ``h_in``
[layers, 1, hidden]; outputs ``command`` [1, 6], ``h_out`` [layers, 1, hidden].
:meth:`Student.forward` runs whole sequences (with episode starts inside them) for truncated
backpropagation through time.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import nn

#: Voxel grid dimensions (x forward, y left, z up), the observation config's default.
VOXELS = (32, 32, 32)
#: Length of the proprioceptive vector.
PROPRIO = 19
#: Length of the privileged ray scan the belief decoder reconstructs.
RAYS = 128
#: Longest ray distance (the ray scan's default ``max_range``), metres.
RAY_RANGE = 3.0


@dataclass
class StudentConfig:
    """Sizes of the student network (the defaults are the shipped student)."""

    #: Output channels of the three Conv3d layers (kernel 4 stride 4, then 2/2 twice).
    channels: tuple = (8, 32, 64)
    #: Voxel latent size (after the linear layer on the flattened conv output).
    latent: int = 128
    #: GRU hidden size (the paper: 128).
    hidden: int = 128
    #: GRU layers (the paper: 2).
    layers: int = 2
    #: Hidden sizes of the MLP head.
    head: tuple = (128, 64)
    #: Hidden sizes of the belief decoder.
    decoder: tuple = (128,)

    def to_dict(self) -> dict:
        """The config as JSON-ready values."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @staticmethod
    def from_dict(d: dict) -> "StudentConfig":
        """The inverse of :meth:`to_dict`."""
        return StudentConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


#: A tiny network for smoke runs and CI (same graph, fewer weights).
SMOKE = StudentConfig(channels=(4, 8, 8), latent=16, hidden=16, layers=2, head=(16,), decoder=(16,))


def proprio_normaliser(action_low, action_high):
    """Shift and scale of each proprio term (README "Observations"; ``(p - shift) / scale`` is
    of order 1 over the terms' physical ranges): velocities by the speed limits, rates by
    1 rad/s, gravity around (0, 0, -1), body height around 0.45 m, the goal by 4 m, the time
    fraction around 0.5, the last command by the command limits."""
    low = torch.as_tensor(action_low, dtype=torch.float32)
    high = torch.as_tensor(action_high, dtype=torch.float32)
    shift = torch.tensor([0, 0, 0, 0, 0, 0, 0, 0, -1, 0.45, 0, 0, 0.5], dtype=torch.float32)
    scale = torch.tensor([1, 0.5, 0.5, 1, 1, 1, 0.3, 0.3, 0.1, 0.1, 4, 4, 0.5], dtype=torch.float32)
    return torch.cat([shift, (high + low) / 2]), torch.cat([scale, (high - low) / 2])


class ChannelLayerNorm(nn.Module):
    """LayerNorm over the channel axis of a [B, C, D, H, W] tensor (per voxel cell)."""

    def __init__(self, channels: int):
        super().__init__()
        self.norm = nn.LayerNorm(channels)

    def forward(self, x):
        return self.norm(x.permute(0, 2, 3, 4, 1)).permute(0, 4, 1, 2, 3)


class VoxelEncoder(nn.Module):
    """Three 3D convolutions, each followed by LayerNorm and ELU (32^3 -> 8^3 -> 4^3 -> 2^3),
    then a linear layer to the latent."""

    def __init__(self, channels=(8, 32, 64), latent=128):
        super().__init__()
        c1, c2, c3 = channels
        cells = (VOXELS[0] // 16) * (VOXELS[1] // 16) * (VOXELS[2] // 16)
        self.net = nn.Sequential(
            nn.Conv3d(1, c1, kernel_size=4, stride=4),
            ChannelLayerNorm(c1),
            nn.ELU(),
            nn.Conv3d(c1, c2, kernel_size=2, stride=2),
            ChannelLayerNorm(c2),
            nn.ELU(),
            nn.Conv3d(c2, c3, kernel_size=2, stride=2),
            ChannelLayerNorm(c3),
            nn.ELU(),
            nn.Flatten(),
            nn.Linear(c3 * cells, latent),
            nn.LayerNorm(latent),
            nn.ELU(),
        )

    def forward(self, voxels):
        return self.net(voxels)


def mlp(sizes) -> nn.Sequential:
    """Linear layers of the given sizes with ELU between them (none after the last)."""
    layers: list = []
    for a, b in zip(sizes[:-2], sizes[1:-1]):
        layers += [nn.Linear(a, b), nn.ELU()]
    layers.append(nn.Linear(sizes[-2], sizes[-1]))
    return nn.Sequential(*layers)


class Student(nn.Module):
    """Voxels + proprioception -> 6D command, with a recurrent belief state.

    Args:
        cfg: the network sizes.
        action_low, action_high: the robot's command limits (the env's action space); the head's
            output in [-1, 1] maps onto them (outside values are clamped by the robot).
    """

    def __init__(self, cfg: StudentConfig, action_low, action_high):
        super().__init__()
        self.cfg = cfg
        self.encoder = VoxelEncoder(cfg.channels, cfg.latent)
        self.belief = nn.GRU(cfg.latent + PROPRIO, cfg.hidden, num_layers=cfg.layers, batch_first=True)
        self.head = mlp([cfg.hidden, *cfg.head, 6])
        self.decoder = mlp([cfg.hidden, *cfg.decoder, RAYS])
        low = torch.as_tensor(action_low, dtype=torch.float32)
        high = torch.as_tensor(action_high, dtype=torch.float32)
        self.register_buffer("act_mid", (high + low) / 2)
        self.register_buffer("act_half", (high - low) / 2)
        shift, scale = proprio_normaliser(low, high)
        self.register_buffer("obs_shift", shift)
        self.register_buffer("obs_scale", scale)
        # the student does not read its last command (proprio terms 13-18): with it, behaviour
        # cloning learns to repeat the previous command (the teacher's commands are smooth),
        # and at test time the student's own errors feed back into it (it drifted sideways at
        # full vy and fell off the terrain)
        mask = torch.ones(PROPRIO)
        mask[13:] = 0.0
        self.register_buffer("obs_mask", mask)

    def normalise_action(self, a: torch.Tensor) -> torch.Tensor:
        """A command in robot units -> the head's units ([-1, 1] within the limits)."""
        return (a - self.act_mid) / self.act_half

    def initial_state(self, batch: int) -> torch.Tensor:
        """Zeros of shape [layers, batch, hidden] (every episode starts from it)."""
        return torch.zeros(self.cfg.layers, batch, self.cfg.hidden)

    def _inputs(self, voxels, proprio):
        z = self.encoder(voxels)
        return torch.cat([z, (proprio - self.obs_shift) / self.obs_scale * self.obs_mask], dim=-1)

    def forward(self, voxels, proprio, first, h):
        """Sequences: voxels [B, T, X, Y, Z], proprio [B, T, 19], first [B, T] (1.0 where an
        episode starts: the state is zeroed before that step), h [layers, B, hidden] ->
        (normalised command [B, T, 6], ray reconstruction / RAY_RANGE [B, T, 128], h)."""
        b, t = proprio.shape[:2]
        x = self._inputs(voxels.reshape(b * t, 1, *voxels.shape[2:]), proprio.reshape(b * t, -1))
        x = x.reshape(b, t, -1)
        keep = (1.0 - first).transpose(0, 1)  # [T, B]
        ys = []
        for k in range(t):
            h = h * keep[k].view(1, b, 1)
            y, h = self.belief(x[:, k : k + 1], h)
            ys.append(y)
        y = torch.cat(ys, dim=1)
        return self.head(y), self.decoder(y), h

    def act(self, voxels, proprio, h_in):
        """One step in the head's units: voxels [B, X, Y, Z] -> (normalised command, h_out)."""
        x = self._inputs(voxels.unsqueeze(1), proprio)
        y, h_out = self.belief(x.unsqueeze(1), h_in)
        return self.head(y[:, -1]), h_out

    def step(self, voxels, proprio, h_in):
        """One policy step, the exported graph: voxels [B, 1, X, Y, Z], proprio [B, 19], h_in
        [layers, B, hidden] -> (command [B, 6] in robot units, h_out)."""
        x = self._inputs(voxels, proprio)
        y, h_out = self.belief(x.unsqueeze(1), h_in)
        return self.head(y[:, -1]) * self.act_half + self.act_mid, h_out


class _StepGraph(nn.Module):
    """:meth:`Student.step` as a module's forward, for ``torch.onnx.export``."""

    def __init__(self, student: Student):
        super().__init__()
        self.student = student

    def forward(self, voxels, proprio, h_in):
        return self.student.step(voxels, proprio, h_in)


def export_onnx(student: Student, path) -> None:
    """Writes ``student``'s step graph to ``path`` under terraingen's ONNX contract (opset 18,
    weights inside the file). Needs ``onnx`` and ``onnxscript`` besides torch."""
    was_training = student.training
    student.eval()
    example = (torch.zeros(1, 1, *VOXELS), torch.zeros(1, PROPRIO), student.initial_state(1))
    try:
        torch.onnx.export(
            _StepGraph(student).eval(),
            example,
            str(path),
            input_names=["voxels", "proprio", "h_in"],
            output_names=["command", "h_out"],
            opset_version=18,
            dynamo=True,
            external_data=False,
            verbose=False,
        )
    finally:
        student.train(was_training)
    strip_source_paths(path)


#: Node metadata the exporter fills with the Python stack (absolute source paths): dropped, so
#: that the same training gives the same file bytes wherever the repository is checked out.
_PATH_METADATA = ("pkg.torch.onnx.stack_trace",)


def strip_source_paths(path) -> None:
    """Removes the exporter's per-node stack traces (which name the training machine's source
    paths) from the ONNX file at ``path``, in place; the graph and weights are unchanged."""
    import onnx

    model = onnx.load(str(path))

    def strip(graph):
        for node in graph.node:
            keep = [p for p in node.metadata_props if p.key not in _PATH_METADATA]
            del node.metadata_props[:]
            node.metadata_props.extend(keep)
            for attr in node.attribute:
                if attr.HasField("g"):
                    strip(attr.g)
                for g in attr.graphs:
                    strip(g)

    strip(model.graph)
    tmp = Path(str(path) + ".tmp")
    onnx.save(model, str(tmp))
    tmp.replace(path)
