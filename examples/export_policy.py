"""Export a student navigation policy to ONNX for `terraingen eval`.

The student reads the occupancy voxel grid and the proprioceptive vector, keeps a GRU hidden
state between policy steps, and outputs the 6D command. The file follows terraingen's ONNX
I/O contract (README "ONNX policies"):

    inputs   voxels   f32 [1, 1, 32, 32, 32]  batch, channel, x forward, y left, z up
             proprio  f32 [1, 19]
             h_in     f32 [1, 1, 64]          nn.GRU's (num_layers, batch, hidden)
    outputs  command  f32 [1, 6]              vx m/s, vy m/s, yaw rate rad/s, roll rad,
                                              pitch rad, body height m
             h_out    f32 [1, 1, 64]          fed back as h_in at the next step

Other accepted inputs are `height_scan` f32 [1, 208] and `rays` f32 [1, 128]; use any subset.
terraingen starts h_in at zeros each episode. Train the student as you like; only the
interface matters. It uses torch's current ONNX exporter (`dynamo=True`, built on
torch.export), which needs torch >= 2.6, onnx and onnxscript:

    pip install torch onnx onnxscript
    python examples/export_policy.py student.onnx
    terraingen eval --policy student.onnx --policy builtin:high --courses all \
        --trials 10 --out results/
"""

import os
import sys

import onnx
import torch
from torch import nn

VOXELS = (32, 32, 32)  # ObservationConfig voxels.dims: x, y, z
PROPRIO = 19
HIDDEN = 64


class Student(nn.Module):
    """Conv3d encoder of the voxel grid + GRU over (voxel features, proprio) + linear head."""

    def __init__(self):
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Conv3d(1, 8, kernel_size=4, stride=4),  # 32³ -> 8³
            nn.ReLU(),
            nn.Conv3d(8, 16, kernel_size=2, stride=2),  # 8³ -> 4³
            nn.ReLU(),
            nn.Flatten(),  # 16 * 4³ = 1024
        )
        features = 16 * (VOXELS[0] // 8) * (VOXELS[1] // 8) * (VOXELS[2] // 8)
        self.gru = nn.GRU(features + PROPRIO, HIDDEN, batch_first=True)
        self.head = nn.Linear(HIDDEN, 6)

    def forward(self, voxels, proprio, h_in):
        # voxels [B, 1, X, Y, Z] (Conv3d's N, C, D, H, W with D = x forward),
        # proprio [B, 19], h_in [1, B, 64]
        x = torch.cat([self.encoder(voxels), proprio], dim=1)
        y, h_out = self.gru(x.unsqueeze(1), h_in)  # one time step per policy step
        command = self.head(y[:, -1])
        return command, h_out


def export(path):
    model = Student().eval()
    # load your trained weights here, e.g. model.load_state_dict(torch.load("student.pt"))
    example = (
        torch.zeros(1, 1, *VOXELS),
        torch.zeros(1, PROPRIO),
        torch.zeros(1, 1, HIDDEN),
    )
    torch.onnx.export(
        model,
        example,
        path,
        input_names=["voxels", "proprio", "h_in"],
        output_names=["command", "h_out"],
        opset_version=18,
        # terraingen fixes a symbolic batch to 1, so a dynamic batch is optional:
        # dynamic_shapes={"voxels": {0: "batch"}, "proprio": {0: "batch"}, "h_in": {1: "batch"}},
        dynamo=True,
        external_data=False,  # the weights inside the .onnx file, not in a .onnx.data beside it
        verbose=False,
    )
    # read the file back: what terraingen will see
    saved = onnx.load(path)
    onnx.checker.check_model(saved)

    def describe(values):
        return ", ".join(
            f"{v.name} {[d.dim_value or d.dim_param for d in v.type.tensor_type.shape.dim]}"
            for v in values
        )

    print(
        f"wrote {path} ({os.path.getsize(path)} bytes, opset "
        f"{max(o.version for o in saved.opset_import if o.domain in ('', 'ai.onnx'))}): "
        f"inputs {describe(saved.graph.input)}; outputs {describe(saved.graph.output)}"
    )


if __name__ == "__main__":
    export(sys.argv[1] if len(sys.argv) > 1 else "student.onnx")
