"""Export a student navigation policy to ONNX for `terraingen eval`.

The student (terraingen.train.student, the paper's architecture: Conv3d + LayerNorm + ELU voxel
encoder, two-layer GRU belief encoder, MLP head) reads the occupancy voxel grid and the
proprioceptive vector, keeps a GRU hidden state between policy steps, and outputs the 6D
command. The file follows terraingen's ONNX I/O contract (README "ONNX policies"):

    inputs   voxels   f32 [1, 1, 32, 32, 32]  batch, channel, x forward, y left, z up
             proprio  f32 [1, 19]
             h_in     f32 [2, 1, 128]         nn.GRU's (num_layers, batch, hidden)
    outputs  command  f32 [1, 6]              vx m/s, vy m/s, yaw rate rad/s, roll rad,
                                              pitch rad, body height m
             h_out    f32 [2, 1, 128]         fed back as h_in at the next step

Other accepted inputs are `height_scan` f32 [1, 208] and `rays` f32 [1, 128]; use any subset.
terraingen starts h_in at zeros each episode. It uses torch's current ONNX exporter
(`dynamo=True`, built on torch.export), which needs torch >= 2.6, onnx and onnxscript
(`pip install ".[train]"` at the repository root installs them with terraingen):

    python examples/export_policy.py student.onnx                        # random weights
    python examples/export_policy.py student.onnx --small                # a tiny random net
    python examples/export_policy.py student.onnx --weights out/train/student.pt
    terraingen eval --policy student.onnx --policy builtin:high --courses all --out results/

`python -m terraingen.train` trains such a student by DAgger and exports it the same way.
"""

import argparse
import os

import onnx
import torch

from terraingen.train.student import SMOKE, Student, StudentConfig, export_onnx

# The robot's command limits (vx, vy, yaw rate, roll, pitch, body height): the env's action
# space, `terraingen.gym.ConfinedNavVecEnv(...).single_action_space`.
LOW = [-1.0, -0.5, -1.0, -0.4, -0.4, 0.25]
HIGH = [1.0, 0.5, 1.0, 0.4, 0.4, 0.60]


def describe(values):
    return ", ".join(
        f"{v.name} {[d.dim_value or d.dim_param for d in v.type.tensor_type.shape.dim]}" for v in values
    )


def main():
    p = argparse.ArgumentParser(description="Export a terraingen student policy to ONNX.")
    p.add_argument("path", nargs="?", default="student.onnx", help="output file (default student.onnx)")
    p.add_argument("--small", action="store_true", help="a tiny randomly initialised network")
    p.add_argument("--weights", help="a student.pt written by `python -m terraingen.train`")
    a = p.parse_args()
    if a.weights:
        from terraingen.train.dagger import load

        model = load(a.weights)
    else:
        torch.manual_seed(0)
        model = Student(SMOKE if a.small else StudentConfig(), LOW, HIGH)
    export_onnx(model.eval(), a.path)
    # read the file back: what terraingen will see
    saved = onnx.load(a.path)
    onnx.checker.check_model(saved)
    opset = max(o.version for o in saved.opset_import if o.domain in ("", "ai.onnx"))
    print(
        f"wrote {a.path} ({os.path.getsize(a.path)} bytes, opset {opset}): "
        f"inputs {describe(saved.graph.input)}; outputs {describe(saved.graph.output)}"
    )


if __name__ == "__main__":
    main()
