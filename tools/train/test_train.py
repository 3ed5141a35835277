#!/usr/bin/python3
"""End-to-end test of the training pipeline in seconds (ctest: train_pipeline).

Writes a tiny synthetic dataset in swept-gen's format, trains a 2x16 network for 2 epochs on one
thread (deterministic), exports it, and checks every artefact. With --out DIR the run directory is
kept there: ctest's net_golden_fresh then checks the export with the C++ CpuEvaluator.
"""
import argparse
import csv
import json
import os
import shutil
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import export  # noqa: E402
import train  # noqa: E402
import score  # noqa: E402
from dataset import DatasetError, SweptDataset, add_synthetic_bound, add_synthetic_features, write_synthetic  # noqa: E402

OUT = None
OUT_BOUND = None


class TrainPipelineTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="swept-train-test-")
        cls.data = write_synthetic(os.path.join(cls.tmp, "data"), motions=40, points_per_motion=300, seed=5,
                                   shards_per_split=2)
        cls.run_dir = OUT or os.path.join(cls.tmp, "run")
        if os.path.isdir(cls.run_dir):
            shutil.rmtree(cls.run_dir)
        cls.results = train.main(["--data", cls.data, "--out", cls.run_dir, "--blocks", "2", "--width", "16",
                                  "--epochs", "2", "--batch", "256", "--threads", "1", "--precision", "fp32",
                                  "--seed", "3"])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def test_dataset_reads_every_shard(self):
        ds = SweptDataset(self.data)
        self.assertEqual(sum(len(s) for s in ds.splits.values()), 40 * 300)
        train_split = ds.splits["train"]
        # Motion indices were offset per shard: every point's motion row is one of its split's.
        self.assertEqual(int(train_split.motion.max()) + 1, train_split.motions.shape[0])
        offset, scale, source = ds.normalization()
        self.assertIn("manifest", source)
        np.testing.assert_allclose(offset[:3], [0.0, 0.0, 0.6], atol=1e-6)
        np.testing.assert_allclose(scale[3:], 1 / np.pi, rtol=1e-6)

    def test_dataset_refuses_a_broken_shard(self):
        broken = os.path.join(self.tmp, "broken")
        shutil.copytree(self.data, broken)
        np.save(os.path.join(broken, "shard-00000", "distance.npy"), np.zeros(7, np.float32))
        with self.assertRaises(DatasetError):
            SweptDataset(broken)

    def test_log_curves_and_results(self):
        with open(os.path.join(self.run_dir, "log.csv")) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual([int(r["epoch"]) for r in rows], [1, 2])
        self.assertLess(float(rows[1]["val_loss_mm"]), float(rows[0]["val_loss_mm"]), "training did not learn")
        with open(os.path.join(self.run_dir, "loss.png"), "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        with open(os.path.join(self.run_dir, "results.json")) as f:
            results = json.load(f)
        for key in ("test_mae_mm", "test_std_mm", "test_p99_mm"):
            self.assertTrue(np.isfinite(results[key]) and results[key] > 0, key)
        self.assertLessEqual(results["test_mae_mm"], results["test_p99_mm"])
        self.assertEqual(results["best_epoch"], 2)

    def test_export_matches_golden(self):
        tensors, dtypes, meta = export.read_safetensors(os.path.join(self.run_dir, "model.safetensors"))
        self.assertEqual(meta["robot_hash"], "synthetic-0")
        self.assertEqual(json.loads(meta["training"])["epochs"], 2)
        with open(os.path.join(self.run_dir, "golden.json")) as f:
            golden = json.load(f)
        points, motions = np.array(golden["points"]), np.array(golden["motions"])
        self.assertEqual(points.shape[0], 64)
        for k, q in enumerate(motions):
            u = np.concatenate([points, np.repeat(q[None], len(points), 0)], 1)
            out_m = export.folded_forward(tensors, u) * 0.001
            np.testing.assert_allclose(out_m, golden["distance"][k], rtol=1e-5, atol=1e-6)


class TrainBoundPipelineTest(unittest.TestCase):
    """The same with the bound as an input that the network corrects (--bound)."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="swept-train-bound-test-")
        cls.data = write_synthetic(os.path.join(cls.tmp, "data"), motions=40, points_per_motion=300, seed=6)
        cls.settings = add_synthetic_bound(cls.data, clamp=2.0, slack=0.03)
        cls.run_dir = OUT_BOUND or os.path.join(cls.tmp, "run")
        if os.path.isdir(cls.run_dir):
            shutil.rmtree(cls.run_dir)
        cls.results = train.main(["--data", cls.data, "--out", cls.run_dir, "--blocks", "2", "--width", "16",
                                  "--epochs", "2", "--batch", "256", "--threads", "1", "--precision", "fp32",
                                  "--seed", "3", "--bound", "--near-weight", "4"])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def test_dataset_needs_the_bound_labels(self):
        bare = write_synthetic(os.path.join(self.tmp, "bare"), motions=10, points_per_motion=20, seed=1)
        with self.assertRaisesRegex(DatasetError, "swept-label-bound"):
            SweptDataset(bare, bound=True)
        ds = SweptDataset(self.data, bound=True)
        split = ds.splits["train"]
        self.assertEqual(split.inputs(torch_arange(5)).shape, (5, 3 + 1 + 12))
        np.testing.assert_allclose(split.inputs(torch_arange(5))[:, 3].numpy(), split.bound[:5].numpy())

    def test_correcting_the_bound_beats_the_bound(self):
        # b is d - 30 mm: the output must be b plus a learnt correction (without the base the error
        # is hundreds of mm after two epochs, as in TrainPipelineTest).
        self.assertLess(self.results["test_mae_mm"], 20.0)

    def test_export_says_bound_input_and_matches_golden(self):
        tensors, _, meta = export.read_safetensors(os.path.join(self.run_dir, "model.safetensors"))
        self.assertEqual(meta["format_version"], "2")
        self.assertEqual(meta["input_layout"], "x,y,z,b,q0[6],q1[6]")
        self.assertEqual(json.loads(meta["bound_input"]), self.settings)
        self.assertEqual(tensors["input.weight"].shape, (16, 16))
        with open(os.path.join(self.run_dir, "golden.json")) as f:
            golden = json.load(f)
        points, motions, bound = np.array(golden["points"]), np.array(golden["motions"]), np.array(golden["bound"])
        for k, q in enumerate(motions):
            u = np.concatenate([points, bound[k][:, None], np.repeat(q[None], len(points), 0)], 1)
            out_m = export.folded_forward(tensors, u, base=True) * 0.001
            np.testing.assert_allclose(out_m, golden["distance"][k], rtol=1e-5, atol=1e-6)


class TrainFineTuneTest(unittest.TestCase):
    """--init from a model file (BatchNorms folded) and the quantile loss of --over-weight."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="swept-train-finetune-test-")
        cls.data = write_synthetic(os.path.join(cls.tmp, "data"), motions=40, points_per_motion=300, seed=8)
        add_synthetic_bound(cls.data, clamp=2.0, slack=0.03)
        cls.base_dir, cls.tuned_dir = os.path.join(cls.tmp, "base"), os.path.join(cls.tmp, "tuned")
        cls.common = ["--data", cls.data, "--blocks", "2", "--width", "16", "--batch", "256", "--threads", "1",
                      "--precision", "fp32", "--seed", "3", "--bound"]
        train.main(cls.common + ["--out", cls.base_dir, "--epochs", "3"])
        cls.file = os.path.join(cls.base_dir, "model.safetensors")
        # Over-predictions weigh 9 under-predictions everywhere (--near-band 10 m): the 10 % quantile.
        cls.results = train.main(cls.common + ["--out", cls.tuned_dir, "--epochs", "4", "--lr", "0.02", "--init", cls.file,
                                               "--over-weight", "9", "--near-band", "10"])
        ds = SweptDataset(cls.data, bound=True)
        cls.test = ds.splits["test"]

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def errors(self, model):
        import torch
        return train.signed_errors(model, self.test, torch.device("cpu"), "fp32", 4096)[0].numpy()

    def test_init_starts_from_the_files_function(self):
        base, _ = export.load_checkpoint(os.path.join(self.base_dir, "best.pt"))
        np.testing.assert_allclose(self.errors(export.unfold(self.file)), self.errors(base), atol=1e-3)
        # What train.py loads: init_from gives the model the file's function, and asks to freeze.
        import torch
        from model import SweptNet
        fresh = SweptNet(6, 2, 16, bound=SweptDataset(self.data, bound=True).bound)
        self.assertTrue(train.init_from(fresh, self.file, "synthetic-0", "linear"))
        np.testing.assert_allclose(self.errors(fresh.eval()), self.errors(base), atol=1e-3)

    def test_the_fine_tune_kept_the_frozen_statistics(self):
        # Its BatchNorms stayed in eval mode: the identity statistics of unfold, not batch ones.
        tuned, ckpt = export.load_checkpoint(os.path.join(self.tuned_dir, "best.pt"))
        self.assertTrue(ckpt["frozen_batchnorm"])
        for block in tuned.blocks:
            np.testing.assert_array_equal(block.bn.running_mean.numpy(), 0.0)
            np.testing.assert_allclose(block.bn.running_var.numpy(), 1.0 - block.bn.eps)
        # A checkpoint of it fine-tunes frozen again; another motion type or robot is refused.
        from model import SweptNet
        again = SweptNet(6, 2, 16, bound=SweptDataset(self.data, bound=True).bound)
        self.assertTrue(train.init_from(again, os.path.join(self.tuned_dir, "best.pt"), "synthetic-0", "linear"))
        with self.assertRaisesRegex(SystemExit, "trained on linear motions, the dataset holds spline"):
            train.init_from(again, self.file, "synthetic-0", "spline")
        with self.assertRaisesRegex(SystemExit, "robot hash synthetic-0, the dataset is of other"):
            train.init_from(again, self.file, "other", "linear")

    def test_the_quantile_loss_predicts_low(self):
        base, _ = export.load_checkpoint(os.path.join(self.base_dir, "best.pt"))
        tuned, _ = export.load_checkpoint(os.path.join(self.tuned_dir, "best.pt"))
        over_base, over_tuned = np.mean(self.errors(base) > 0), np.mean(self.errors(tuned) > 0)
        self.assertLess(over_tuned, 0.15, f"share of over-predictions {over_tuned:.2f} (before the fine-tune {over_base:.2f})")
        self.assertLess(over_tuned, over_base - 0.3)
        self.assertIn("over-predictions within 10 m weigh 9", self.results["loss"])
        self.assertEqual(self.results["init"], self.file)

    def test_export_records_the_first_loop_slack(self):
        out = os.path.join(self.tmp, "slack.safetensors")
        export.main([os.path.join(self.tuned_dir, "best.pt"), "--out", out, "--first-loop-slack", "0.0075"])
        record = json.loads(export.read_safetensors(out)[2]["training"])
        self.assertEqual(record["first_loop_slack_m"], 0.0075)
        self.assertEqual(record["init"], self.file)
        for bad in ("2", "-0.001", "nan"):
            with self.assertRaisesRegex(SystemExit, "--first-loop-slack expected a value in \\[0, 1\\] m"):
                export.main([os.path.join(self.tuned_dir, "best.pt"), "--out", out, "--first-loop-slack", bad])

    def test_pinball_loss_values(self):
        import torch
        error, target = torch.tensor([2.0, -2.0, 2.0]), torch.tensor([1.0, 1.0, 500.0])
        # near (|t| < 100): 2 * 3 (over, weight 3) and 2; far: 2 at weight 1 whatever its sign.
        self.assertAlmostEqual(train.weighted_l1(error, target, 1.0, 100.0, 3.0).item(), (6 + 2 + 2) / 3, places=5)
        self.assertAlmostEqual(train.weighted_l1(error, target, 2.0, 100.0, 3.0).item(), (12 + 4 + 2) / 5, places=5)

    def test_bad_init_and_weights_are_refused(self):
        with self.assertRaisesRegex(SystemExit, "--init .* must match"):
            train.main([a if a != "16" else "8" for a in self.common] +
                       ["--out", os.path.join(self.tmp, "x"), "--epochs", "1", "--init", self.file])
        for bad in ("0", "-1", "nan", "inf"):
            with self.assertRaisesRegex(SystemExit, "--over-weight must be a finite number > 0"):
                train.main(self.common + ["--out", os.path.join(self.tmp, "y"), "--epochs", "1", "--over-weight", bad])
            with self.assertRaisesRegex(SystemExit, "--near-band must be a finite number of metres > 0"):
                train.main(self.common + ["--out", os.path.join(self.tmp, "y"), "--epochs", "1", "--near-band", bad])


class TrainFeaturesPipelineTest(unittest.TestCase):
    """Per-motion input features (--motion-features) with the bound: they train, score.py scores
    the checkpoint as train.py did, and export refuses them (no engine computes them)."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="swept-train-features-test-")
        cls.data = write_synthetic(os.path.join(cls.tmp, "data"), motions=40, points_per_motion=300, seed=7)
        add_synthetic_bound(cls.data, clamp=2.0, slack=0.03)
        cls.spec = add_synthetic_features(cls.data)
        cls.run_dir = os.path.join(cls.tmp, "run")
        cls.args = ["--data", cls.data, "--out", cls.run_dir, "--blocks", "2", "--width", "16", "--epochs", "2",
                    "--batch", "256", "--threads", "1", "--precision", "fp32", "--seed", "3", "--bound",
                    "--motion-features"]
        cls.results = train.main(cls.args + ["--no-export"])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def test_inputs_carry_each_points_motion_features(self):
        bare = write_synthetic(os.path.join(self.tmp, "bare"), motions=10, points_per_motion=20, seed=1)
        with self.assertRaisesRegex(DatasetError, "swept-label-features"):
            SweptDataset(bare, features=True)
        ds = SweptDataset(self.data, bound=True, features=True)
        split = ds.splits["train"]
        u = split.inputs(torch_arange(len(split)))
        self.assertEqual(u.shape, (len(split), 3 + 1 + 12 + 6))
        np.testing.assert_array_equal(u[:, 16:].numpy(), split.features[split.motion].numpy())
        offset, scale, source = ds.normalization()
        self.assertEqual(offset.shape, (22,))
        self.assertIn("f: the sampling box", source)
        np.testing.assert_allclose(offset[16:19], offset[:3])

    def test_it_trains_and_score_agrees_with_train(self):
        self.assertEqual(self.results["motion_features"], {"count": 6, "spec": self.spec["spec"]})
        self.assertLess(self.results["test_mae_mm"], 20.0)  # as TrainBoundPipelineTest: b plus a correction
        out = score.main([os.path.join(self.run_dir, "best.pt"), "--data", self.data, "--threads", "1"])
        self.assertAlmostEqual(out["mae_mm"], self.results["test_mae_mm"], delta=1e-3)
        self.assertAlmostEqual(out["right"] + out["false_positive"] + out["false_negative"], 1.0, places=9)

    def test_export_refuses_it(self):
        with self.assertRaises(SystemExit) as e:
            train.main(self.args)
        self.assertIn("--no-export", str(e.exception))
        model, _ = export.load_checkpoint(os.path.join(self.run_dir, "best.pt"))
        with self.assertRaisesRegex(ValueError, "motion features"):
            export.export(model, os.path.join(self.tmp, "x.safetensors"), "synthetic", "synthetic-0", "linear", {})


def torch_arange(n):
    import torch
    return torch.arange(n)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", help="keep the run directory here (for the C++ golden check)")
    ap.add_argument("--out-bound", help="keep the bound-input run directory here (for the C++ golden check)")
    args, rest = ap.parse_known_args()
    OUT = args.out
    OUT_BOUND = args.out_bound
    unittest.main(argv=[sys.argv[0]] + rest)
