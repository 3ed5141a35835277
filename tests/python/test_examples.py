"""The examples and the README's "From Python" snippet run as tests; the snippet must print the
numbers swept-bench prints for the same scene and model."""
import os
import pathlib
import re
import subprocess
import sys

import pytest

from conftest import BIN, KR6_URDF, LINEAR_MODEL, SOURCE
from daemon import sweptd

OUT = pathlib.Path(os.environ.get("SWEPT_OUT_DIR", "."))


def run(args, timeout=240):
    r = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=SOURCE)
    assert r.returncode == 0, f"{args} exited {r.returncode}:\n{r.stdout}\n{r.stderr}"
    return r.stdout


def test_box_world_example_draws_its_picture():
    OUT.mkdir(parents=True, exist_ok=True)
    png = OUT / "box_world.png"
    png.unlink(missing_ok=True)
    out = run([str(SOURCE / "examples/box_world.py"), "--seed", "3", "--goals", "30", "--out", str(png)])
    assert re.search(r"GCC-NN: (motion \d+|no free motion)", out) and "GCC0:" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_cell_controller_example_against_sweptd(tmp_path):
    partition = f"swept-py-cell-{os.getpid()}"
    with sweptd(tmp_path, [("kr6-linear", LINEAR_MODEL)], partition):
        out = run([str(SOURCE / "examples/cell_controller.py"), "--partition", partition, "--cycles", "3",
                   "--candidates", "8"])
    assert "kr6-linear" in out
    assert len(re.findall(r"^cycle \d: ", out, re.M)) == 3, out


def readme_snippet():
    text = (SOURCE / "README.md").read_text()
    section = text[text.index("## From Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_snippet_prints_the_bench_numbers():
    snippet = readme_snippet()
    assert len(snippet.strip().splitlines()) <= 16
    out = run(["-c", snippet])
    got = re.search(r"free ([0-9.]+)%, accuracy ([0-9.]+)%, false positives ([0-9.]+)%, false negatives ([0-9.]+)%", out)
    assert got, out
    bench = subprocess.run([str(BIN / "swept-bench"), "boxworld", "--model", str(LINEAR_MODEL), "--robot", str(KR6_URDF),
                            "--scenes", "1", "--seed", "1", "--permutations", "10"],
                           check=True, capture_output=True, text=True, timeout=240).stdout
    rows = ["collision-free motions", "accuracy", r"false positives \(predicted collision, free\)",
            r"false negatives \(predicted free, collides\)"]
    want = [re.search(rf"\| {r} \| ([0-9.]+) %", bench).group(1) for r in rows]
    assert list(got.groups()) == want, f"README snippet printed {got.groups()}, swept-bench {want}:\n{bench}"
