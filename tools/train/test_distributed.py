#!/usr/bin/python3
"""Data-parallel training gives what one process gives (ctest: train_distributed).

The same tiny synthetic dataset and seed, trained once in one process and once over 2 CPU processes
(gloo, started as torchrun starts them) with the same global batch. Each process takes half of every global batch and
DDP averages the gradients, so the runs differ only where BatchNorm normalizes each process's half
on its own statistics (gloo has no SyncBatchNorm). The tolerance below is what that allows: the
per-epoch losses and the test MAE within 1 % of the single process, and the runs must differ from a
run with another seed by more than they differ from each other (so the check can fail).
"""
import csv
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from dataset import write_synthetic  # noqa: E402

TOLERANCE = 0.01  # relative, see the docstring (measured: 0.03 % on the test MAE; another seed: 2 %)


def train_args(data, out, seed=3):
    return ["--data", data, "--out", out, "--blocks", "2", "--width", "16", "--epochs", "8", "--batch", "1024", "--lr", "0.01",
            "--threads", "1", "--precision", "fp32", "--seed", str(seed), "--no-export"]


def run(cmd):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    if p.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p.stdout


# Failures of the rendezvous itself, not of training: the free port the test probed can be taken
# by another process (the suite runs DDS tests beside this one) before rank 0 binds it.
RENDEZVOUS_ERRORS = ("address already in use", "connection refused", "connection reset", "rendezvous")


def run_ranks(cmd, world, attempts=3):
    """run_ranks_once, again on a new port (at most `attempts` times in all) when a rank failed in the
    rendezvous (RENDEZVOUS_ERRORS); any other failure is raised at once."""
    for attempt in range(attempts):
        try:
            return run_ranks_once(cmd, world)
        except AssertionError as e:
            if attempt + 1 == attempts or not any(m in str(e).lower() for m in RENDEZVOUS_ERRORS):
                raise
            print(f"rendezvous failed (attempt {attempt + 1}), retrying on a new port:\n{e}", file=sys.stderr)


def run_ranks_once(cmd, world):
    """Starts `world` ranks with the environment torchrun gives them (env:// rendezvous on a free
    loopback port). Debian's torchrun (torch 1.13) fails under Python 3.11 before it starts any
    worker (its --redirects parsing returns None), so the test does what torchrun would; on the GPU
    machine's PyTorch 2.x, torchrun itself runs the same train.py."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs = []
    for rank in range(world):
        env = dict(os.environ, OMP_NUM_THREADS="1", RANK=str(rank), LOCAL_RANK=str(rank), WORLD_SIZE=str(world),
                   LOCAL_WORLD_SIZE=str(world), MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env))
    outputs = []
    for rank, p in enumerate(procs):
        out, err = p.communicate(timeout=300)
        if p.returncode != 0:
            for q in procs:
                q.kill()
            raise AssertionError(f"rank {rank} of {' '.join(cmd)} failed ({p.returncode}):\n{out}\n{err}")
        outputs.append(out)
    return "".join(outputs)


def results(out):
    with open(os.path.join(out, "results.json")) as f:
        r = json.load(f)
    with open(os.path.join(out, "log.csv")) as f:
        r["log"] = list(csv.DictReader(f))
    return r


class DistributedTrainingTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="swept-ddp-test-")
        data = write_synthetic(os.path.join(cls.tmp, "data"), motions=40, points_per_motion=300, seed=5,
                               shards_per_split=2)
        train_py = os.path.join(HERE, "train.py")
        cls.one = os.path.join(cls.tmp, "one")
        cls.two = os.path.join(cls.tmp, "two")
        cls.other = os.path.join(cls.tmp, "other-seed")
        run([sys.executable, train_py] + train_args(data, cls.one))
        run([sys.executable, train_py] + train_args(data, cls.other, seed=4))
        cls.log = run_ranks([sys.executable, train_py] + train_args(data, cls.two), 2)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def test_two_processes_ran_and_rank_0_alone_wrote(self):
        two = results(self.two)
        self.assertEqual(two["processes"], 2)
        self.assertEqual(results(self.one)["processes"], 1)
        self.assertEqual(self.log.count("test: MAE"), 1, self.log)
        self.assertIn("over 2 processes", self.log)

    def test_same_result_as_one_process_within_tolerance(self):
        one, two, other = results(self.one), results(self.two), results(self.other)
        self.assertEqual(len(one["log"]), len(two["log"]))
        for a, b in zip(one["log"], two["log"]):
            for key in ("train_loss_mm", "val_loss_mm"):
                x, y = float(a[key]), float(b[key])
                self.assertLess(abs(x - y), TOLERANCE * x, f"epoch {a['epoch']} {key}: 1 process {x}, 2 processes {y}")
        mae_one, mae_two, mae_other = one["test_mae_mm"], two["test_mae_mm"], other["test_mae_mm"]
        self.assertLess(abs(mae_one - mae_two), TOLERANCE * mae_one, f"test MAE {mae_one} vs {mae_two}")
        self.assertLess(abs(mae_one - mae_two), abs(mae_one - mae_other),
                        f"2 processes ({mae_two}) should be nearer one process ({mae_one}) than another seed ({mae_other})")


if __name__ == "__main__":
    unittest.main()
