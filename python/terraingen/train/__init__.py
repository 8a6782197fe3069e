"""Training terraingen's student policy (needs the ``train`` extra: torch, onnx, onnxscript, tqdm).

- :mod:`terraingen.train.student`: the paper's student network (Conv3d voxel encoder with
  LayerNorm and ELU, two-layer GRU belief encoder, belief decoder, MLP head) and its ONNX export
  under the harness's contract.
- :mod:`terraingen.train.dagger`: DAgger distillation of the built-in privileged teacher in
  :class:`terraingen.gym.ConfinedNavVecEnv` on random WFC training terrains.
- ``python -m terraingen.train --out DIR`` runs it (``--smoke``: seconds, a tiny network).
"""
