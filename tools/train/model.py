"""The paper's network (section V-A), in its training form.

Input u = (x, y, z, q0[dof], q1[dof]) in SI units (metres, radians). The model normalizes it,
u_n = (u - input_offset) * input_scale, with buffers taken from the dataset (the sampling box for
x, the joint limits for q), then

    h_0 = Linear_in(u_n)                                    in_dim -> n_dim
    h_i = h_{i-1} + BN_i(ReLU(Linear_i(cat[h_{i-1}, u_n])))  (n_dim + in_dim) -> n_dim, i = 1..n_b
    out = Linear_out(h_{n_b})                                n_dim -> 1, signed distance in mm

How the jump connection enters the next block: the network input u_n is concatenated AFTER the
previous block's output h_{i-1} (h first, then u_n, in the order x, y, z, q0, q1), and that
(n_dim + in_dim)-vector is the input of block i's Linear. The skip connection adds h_{i-1} alone
(not the concatenated input) to the block's output. The last block's output goes to the output
layer without a concatenation. This is exactly swept/network.hpp's inference form; export.py folds
each BatchNorm into it.

Output unit: millimetres, as the paper trains (so a 16-bit variant keeps sub-mm resolution).

Bound input (issue 12; swept/network.hpp "Bound input"): with `bound` (the settings dict that
swept-label-bound wrote to the dataset's bound.json: sphere_cell, max_step, chunk, clamp_m, base)
the input is u = (x, y, z, b, q0, q1), b = min(LB(x), clamp) the certified swept-sphere lower
bound in metres, and with base the output is b (in mm) plus the network's correction.

Motion features (issue 12; swept/motion_features.hpp): with `features` ({"count": F, "spec": ...},
swept-label-features' features.json) F per-motion values f (world positions of link key points at
a few path parameters, metres) follow q1: u = (x, y, z, [b], q0, q1, f). Like q0 and q1 they depend
on the motion only, so an engine would compute their part of every layer once per motion. None does
(the variant did not pay, tools/train/README.md): export.py refuses such a model.
"""
import torch
from torch import nn


class Block(nn.Module):
    """Linear -> ReLU -> BatchNorm with the jump input and the skip connection."""

    def __init__(self, n_dim: int, in_dim: int):
        super().__init__()
        self.linear = nn.Linear(n_dim + in_dim, n_dim)
        self.bn = nn.BatchNorm1d(n_dim)

    def forward(self, h: torch.Tensor, u_n: torch.Tensor) -> torch.Tensor:
        z = torch.cat([h, u_n.to(h.dtype)], dim=1)
        return h + self.bn(torch.relu(self.linear(z)))


class SweptNet(nn.Module):
    def __init__(self, dof: int = 6, n_b: int = 5, n_dim: int = 512,
                 input_offset=None, input_scale=None, bound=None, features=None):
        super().__init__()
        self.dof, self.n_b, self.n_dim = dof, n_b, n_dim
        self.bound = dict(bound) if bound else None
        self.base = bool(self.bound and self.bound.get("base", True))
        self.features = dict(features) if features else None
        self.in_dim = 3 + 2 * dof + (1 if self.bound else 0) + (int(self.features["count"]) if self.features else 0)
        offset = torch.zeros(self.in_dim) if input_offset is None else torch.as_tensor(input_offset, dtype=torch.float32)
        scale = torch.ones(self.in_dim) if input_scale is None else torch.as_tensor(input_scale, dtype=torch.float32)
        if offset.shape != (self.in_dim,) or scale.shape != (self.in_dim,):
            raise ValueError(f"normalization must have {self.in_dim} entries, got {tuple(offset.shape)} and {tuple(scale.shape)}")
        self.register_buffer("input_offset", offset.clone())
        self.register_buffer("input_scale", scale.clone())
        self.input = nn.Linear(self.in_dim, n_dim)
        self.blocks = nn.ModuleList([Block(n_dim, self.in_dim) for _ in range(n_b)])
        self.output = nn.Linear(n_dim, 1)

    def forward(self, u: torch.Tensor) -> torch.Tensor:
        """u: (batch, in_dim) SI units -> (batch,) signed distance in mm."""
        u_n = (u - self.input_offset) * self.input_scale
        h = self.input(u_n)
        for block in self.blocks:
            h = block(h, u_n)
        out = self.output(h).squeeze(1)
        if self.base:
            out = out + u[:, 3].to(out.dtype) / OUTPUT_SCALE
        return out

    def architecture(self) -> dict:
        a = {"dof": self.dof, "n_b": self.n_b, "n_dim": self.n_dim}
        if self.bound:
            a["bound"] = self.bound
        if self.features:
            a["features"] = self.features
        return a


OUTPUT_UNIT = "mm"
OUTPUT_SCALE = 0.001  # metres per output unit
