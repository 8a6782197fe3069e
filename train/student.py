"""The paper's high-level student: voxel encoder, GRU belief encoder, belief decoder, MLP head.

Miki et al., "Learning to walk in confined spaces using 3D representation", section "High-level
student policy training": a three-layer voxel encoder of 3D convolutions with LayerNorm and ELU
compresses the 32 x 32 x 32 occupancy grid (0.08 m) into a latent; the flattened latent and the
proprioception go into a two-layer GRU belief encoder with hidden size 128; a belief decoder
reconstructs privileged information (here: the teacher's spherical ray scan) from the latent as
an auxiliary loss; an MLP head outputs the 6D command.

`Student.step` is the exported graph (one policy step, the ONNX contract of README "ONNX
policies": inputs `voxels` [1, 1, 32, 32, 32], `proprio` [1, 19], `h_in` [2, 1, 128]; outputs
`command` [1, 6], `h_out` [2, 1, 128]); `Student.forward` runs whole sequences for truncated BPTT.
"""

import torch
from torch import nn

VOXELS = (32, 32, 32)
PROPRIO = 19
RAYS = 128
HIDDEN = 128
LAYERS = 2


class ChannelLayerNorm(nn.Module):
    """LayerNorm over the channel axis of a [B, C, D, H, W] tensor (per voxel cell)."""

    def __init__(self, channels):
        super().__init__()
        self.norm = nn.LayerNorm(channels)

    def forward(self, x):
        return self.norm(x.permute(0, 2, 3, 4, 1)).permute(0, 4, 1, 2, 3)


class VoxelEncoder(nn.Module):
    """Three 3D convolutions, each followed by LayerNorm and ELU: 32^3 -> 8^3 -> 4^3 -> 2^3."""

    def __init__(self, channels=(16, 32, 64), latent=128):
        super().__init__()
        c1, c2, c3 = channels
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
            nn.Linear(c3 * (VOXELS[0] // 16) * (VOXELS[1] // 16) * (VOXELS[2] // 16), latent),
            nn.LayerNorm(latent),
            nn.ELU(),
        )

    def forward(self, voxels):
        return self.net(voxels)


def mlp(sizes):
    layers = []
    for a, b in zip(sizes[:-2], sizes[1:-1]):
        layers += [nn.Linear(a, b), nn.ELU()]
    layers.append(nn.Linear(sizes[-2], sizes[-1]))
    return nn.Sequential(*layers)


class Student(nn.Module):
    """Voxels + proprioception -> 6D command, with a recurrent belief state."""

    def __init__(self, latent=128, hidden=HIDDEN, layers=LAYERS, privileged=RAYS):
        super().__init__()
        self.hidden, self.layers = hidden, layers
        self.encoder = VoxelEncoder(latent=latent)
        self.belief = nn.GRU(latent + PROPRIO, hidden, num_layers=layers, batch_first=True)
        self.head = mlp([hidden, 128, 64, 6])
        self.decoder = mlp([hidden, 128, privileged])

    def initial_state(self, batch):
        return torch.zeros(self.layers, batch, self.hidden)

    def forward(self, voxels, proprio, h):
        """Sequences: voxels [B, T, 1, X, Y, Z], proprio [B, T, P], h [layers, B, hidden] ->
        (command [B, T, 6], reconstruction [B, T, privileged], h)."""
        b, t = proprio.shape[:2]
        z = self.encoder(voxels.reshape(b * t, *voxels.shape[2:])).reshape(b, t, -1)
        y, h = self.belief(torch.cat([z, proprio], dim=-1), h)
        return self.head(y), self.decoder(y), h

    def step(self, voxels, proprio, h_in):
        """One policy step, the exported graph: voxels [B, 1, X, Y, Z], proprio [B, P],
        h_in [layers, B, hidden] -> (command [B, 6], h_out)."""
        z = self.encoder(voxels)
        y, h_out = self.belief(torch.cat([z, proprio], dim=-1).unsqueeze(1), h_in)
        return self.head(y[:, -1]), h_out


class StepGraph(nn.Module):
    """`Student.step` as a module's forward, for torch.onnx.export."""

    def __init__(self, student):
        super().__init__()
        self.student = student

    def forward(self, voxels, proprio, h_in):
        return self.student.step(voxels, proprio, h_in)


def export_onnx(student, path):
    """Writes `student`'s step graph to `path` under terraingen's ONNX contract."""
    student = student.eval()
    example = (
        torch.zeros(1, 1, *VOXELS),
        torch.zeros(1, PROPRIO),
        student.initial_state(1),
    )
    torch.onnx.export(
        StepGraph(student),
        example,
        path,
        input_names=["voxels", "proprio", "h_in"],
        output_names=["command", "h_out"],
        opset_version=18,
        dynamo=True,
        external_data=False,
        verbose=False,
    )
