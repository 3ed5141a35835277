#!/usr/bin/python3
"""Tests of export.py: the BatchNorm fold, the safetensors writer. Runs in seconds (ctest: train_export)."""
import os
import sys
import tempfile
import unittest

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import export  # noqa: E402
from model import SweptNet  # noqa: E402


def model_with_nontrivial_batchnorm(dof=6, n_b=3, n_dim=24, seed=1):
    """BatchNorm statistics and affine parameters far from their defaults, including negative and
    zero gammas (the sign and the degenerate branch of the fold) and large means (the shift that
    must travel along the skip path into later biases)."""
    torch.manual_seed(seed)
    offset = torch.tensor([0.0, 0.0, 0.4] + [0.1] * (2 * dof))
    scale = torch.tensor([1.0, 1.0, 1.2] + [1 / 3.0] * (2 * dof))
    model = SweptNet(dof, n_b, n_dim, offset, scale)
    with torch.no_grad():
        for block in model.blocks:
            bn = block.bn
            bn.running_mean.uniform_(-2, 3)
            bn.running_var.uniform_(0.05, 4)
            bn.weight.uniform_(-2, 2)
            bn.weight[0] = 0.0
            bn.bias.uniform_(-5, 5)
        model.output.bias.fill_(120.0)
    return model.eval()


class FoldTest(unittest.TestCase):
    def test_fold_changes_outputs_by_less_than_1e_5_mm(self):
        for n_b, n_dim in ((3, 24), (5, 64), (0, 8)):
            model = model_with_nontrivial_batchnorm(n_b=n_b, n_dim=n_dim)
            rng = np.random.default_rng(3)
            u = np.concatenate([rng.uniform(-1, 1, (500, 3)), rng.uniform(-3, 3, (500, 12))], 1)
            with torch.no_grad():
                ref = model.double()(torch.from_numpy(u)).numpy()
            folded = export.fold(model)
            out = export.folded_forward(folded, u)
            # Outputs are hundreds of mm: a mistake in the fold would show as mm, not 1e-5 mm.
            self.assertGreater(np.abs(ref).max(), 10.0)
            self.assertLess(np.abs(out - ref).max(), 1e-5, f"{n_b}x{n_dim}")
            self.assertTrue(set(np.unique(np.concatenate([folded[f"blocks.{i}.scale"] for i in range(n_b)] or [[1.0]])))
                            <= {-1.0, 1.0})
            if n_b:
                self.assertIn(-1.0, folded["blocks.0.scale"])

    def test_without_the_shift_propagation_the_fold_is_wrong(self):
        # Guards the test above: a fold that applies each BatchNorm's |a| and sign but drops its
        # shift (which must travel along the skip path into later biases) is off by far more.
        model = model_with_nontrivial_batchnorm()
        u = np.random.default_rng(4).uniform(-1, 1, (100, 15))
        with torch.no_grad():
            ref = model.double()(torch.from_numpy(u)).numpy()
        naive = export.fold(model)
        for i, block in enumerate(model.blocks):
            bn = block.bn
            a = (bn.weight / torch.sqrt(bn.running_var + bn.eps)).detach().double().numpy()
            naive[f"blocks.{i}.bias"] = np.abs(a) * block.linear.bias.detach().double().numpy()
        naive["output.bias"] = model.output.bias.detach().double().numpy()
        self.assertGreater(np.abs(export.folded_forward(naive, u) - ref).max(), 1.0)


class SafetensorsTest(unittest.TestCase):
    def test_round_trip_f32_f16_and_metadata(self):
        model = model_with_nontrivial_batchnorm().float()
        with tempfile.TemporaryDirectory() as d:
            for fp16 in (False, True):
                path = os.path.join(d, "m.safetensors")
                folded = export.export(model, path, "kr6", "abc123", "linear", {"epochs": 2}, fp16=fp16)
                tensors, dtypes, meta = export.read_safetensors(path)
                self.assertEqual(meta["format"], "swept-net")
                self.assertEqual(meta["format_version"], "1")
                self.assertEqual((meta["dof"], meta["blocks"], meta["width"]), ("6", "3", "24"))
                self.assertEqual(meta["input_layout"], "x,y,z,q0[6],q1[6]")
                self.assertEqual((meta["output_unit"], float(meta["output_scale"])), ("mm", 0.001))
                self.assertEqual(set(tensors), set(folded))
                self.assertEqual(dtypes["input_scale"], "F32")
                self.assertEqual(dtypes["blocks.1.weight"], "F16" if fp16 else "F32")
                self.assertEqual(tensors["blocks.1.weight"].shape, (24, 24 + 15))
                tol = 1e-3 if fp16 else 1e-6
                for name, value in folded.items():
                    np.testing.assert_allclose(tensors[name], value, rtol=tol, atol=tol * 1e-2, err_msg=name)
                with open(path, "rb") as f:
                    self.assertEqual((8 + int.from_bytes(f.read(8), "little")) % 8, 0)

    def test_unfold_gives_back_the_files_function(self):
        # train.py --init fine-tunes a shipped file through unfold: its eval-mode output must be
        # the file's (the fold of the original model), also after folding it again.
        model = model_with_nontrivial_batchnorm().float()
        u = np.random.default_rng(5).uniform(-1, 1, (300, 15))
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "m.safetensors")
            folded = export.export(model, path, "kr6", "abc123", "linear", {})
            back = export.unfold(path)
            with torch.no_grad():
                out = back.double()(torch.from_numpy(u)).numpy()
            ref = export.folded_forward(folded, u)
            self.assertGreater(np.abs(ref).max(), 10.0)
            self.assertLess(np.abs(out - ref).max(), 1e-3)  # the file's F32 weights
            self.assertLess(np.abs(export.folded_forward(export.fold(back.float()), u) - ref).max(), 1e-3)
            with open(path, "r+b") as f:  # a file of another format is refused
                raw = f.read()
                f.seek(0)
                f.write(raw.replace(b'"swept-net"', b'"other-net"'))
            with self.assertRaisesRegex(ValueError, "not a swept-net file"):
                export.unfold(path)

    def test_writer_refuses_f16_overflow(self):
        with tempfile.TemporaryDirectory() as d:
            with self.assertRaises(ValueError):
                export.write_safetensors(os.path.join(d, "x"), {"a": np.array([1e6])}, {}, {"a": "F16"})


if __name__ == "__main__":
    unittest.main()
