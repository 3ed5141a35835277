"""Starts sweptd for a test on a partition of its own and stops it with SIGTERM (it must exit 0).
DDS stays on loopback: ctest runs these tests under tests/integration/run_isolated.sh, which sets
CYCLONEDDS_URI to the loopback config and, where possible, a fresh network namespace."""
import contextlib
import json
import os
import signal
import subprocess

from conftest import BIN, KR6_URDF


@contextlib.contextmanager
def sweptd(tmp_path, models, partition, exact_mode="discrete"):
    """models: [(name, file)] for the KR6. Yields the running process."""
    assert "CYCLONEDDS_URI" in os.environ, "run under tests/integration/run_isolated.sh (loopback DDS)"
    config = {
        "models": [{"name": n, "file": str(f), "robot": str(KR6_URDF)} for n, f in models],
        "backend": "cpu", "cpu_threads": 1,
        "limits": {"points_per_scene": 20000, "motions_per_request": 256, "scenes": 8, "scene_memory_mb": 64},
        "exact": {"mode": exact_mode, "robot_geometry": "detailed", "steps": 200},
        # The tests compare with the unculled in-process CpuEvaluator; culling: test_service_core.
        "cull": {"enabled": False},
        "dds": {"domain": 0, "partition": partition},
        "log_level": "warn",
    }
    path = tmp_path / f"sweptd-{partition}.json"
    path.write_text(json.dumps(config))
    log = open(tmp_path / f"sweptd-{partition}.log", "w+")
    proc = subprocess.Popen([str(BIN / "sweptd"), "--config", str(path)], stdout=log, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            rc = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        log.seek(0)
        text = log.read()
        log.close()
        assert rc == 0, f"sweptd exited {rc}:\n{text}"
