"""A real two-node Ray cluster on this computer: a head and a second node started with `ray
start` as separate processes (one CPU each, no dashboard, token authentication with a token in
the cluster's folder), a dataset built on it with the same bytes as a local build, a sweep-like
batch (the regression suite's simulations) spread over both nodes, a worker killed mid-task and
retried, an interrupted build resumed. Both nodes are stopped at the end, whatever happens, by
the ids of the processes they started.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.test_executor import SMALL, index_without_timing, mcap_payloads

if importlib.util.find_spec("ray") is None:
    pytest.skip("needs Ray: pip install 'exotwin[ray]'", allow_module_level=True)

# The cluster's folder (short: Ray's socket paths must stay under 107 characters, which a
# pytest tmp_path can exceed) and its token. Ray reads its authentication settings when it is
# imported, so they are set before that.
ROOT = Path(tempfile.mkdtemp(prefix="exr"))
atexit.register(shutil.rmtree, ROOT, ignore_errors=True)
TOKEN = ROOT / "auth_token"
TOKEN.write_text(secrets.token_hex(32))
TOKEN.chmod(0o600)
os.environ.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN_PATH=str(TOKEN))
os.environ.pop("RAY_ADDRESS", None)

import ray  # noqa: E402

pytestmark = pytest.mark.slow

from exotwin.cli import main  # noqa: E402
from exotwin.errors import ExotwinError  # noqa: E402
from exotwin.jobs import regress  # noqa: E402
from exotwin.jobs.dataset import build_dataset  # noqa: E402
from exotwin.jobs.executor import LocalExecutor  # noqa: E402
from exotwin.jobs.ray_executor import RayExecutor  # noqa: E402
from exotwin.jobs.ray_processes import cluster_pids, stop_cluster  # noqa: E402

START_TIMEOUT_S = 60


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def cluster() -> Iterator[dict[str, Any]]:
    """A head and a second node on 127.0.0.1 (one CPU each); yields address, folders and timings."""
    root = ROOT
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "EXOTWIN_EXECUTOR", "EXOTWIN_RAY_ADDRESS")}
    env.update(RAY_USAGE_STATS_ENABLED="0", EXOTWIN_CACHE=str(root / "cache"))
    ray_bin = str(Path(sys.executable).parent / "ray")
    port = _free_port()
    address = f"127.0.0.1:{port}"
    marker = str(root / "r")
    common = ["--num-cpus", "1", "--node-ip-address", "127.0.0.1", "--disable-usage-stats"]
    head = [ray_bin, "start", "--head", "--port", str(port), "--temp-dir", marker, "--include-dashboard=false",
            "--dashboard-port", str(_free_port()), *common]  # fmt: skip
    node = [ray_bin, "start", "--address", address, *common]
    timings: dict[str, float] = {}
    try:
        for name, cmd in (("head", head), ("node", node)):
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=START_TIMEOUT_S)
            assert proc.returncode == 0, f"ray start ({name}) failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
            timings[name] = time.perf_counter() - t0
        yield {"address": address, "root": root, "timings": timings}
    finally:
        with contextlib.suppress(Exception):
            ray.shutdown()
        stop_cluster(marker)
        assert not cluster_pids(marker), "cluster processes left running"


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local")
    build_dataset(out, **SMALL, executor=LocalExecutor(1))
    return out


def test_dataset_on_the_cluster_matches_a_local_build(
    cluster: dict[str, Any], local_reference: Path, tmp_path: Path, capsys
) -> None:
    assert set(cluster["timings"]) == {"head", "node"}
    t0 = time.perf_counter()
    argv = ["dataset", "--out", str(tmp_path), "--subjects", "2", "--minutes", "0.1", "--tasks", "walk-1.0",
            "--seed", str(SMALL["seed"]), "--person", SMALL["person"], "--executor", "ray",
            "--ray-address", cluster["address"]]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "2 labelled recordings" in out and "executor ray, 2 worker(s)" in out and "dataset: 2 tasks" in out
    assert mcap_payloads(tmp_path) == mcap_payloads(local_reference)
    assert index_without_timing(tmp_path) == index_without_timing(local_reference)
    assert time.perf_counter() - t0 < 90


def test_a_sweep_spreads_over_both_nodes(cluster: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("EXOTWIN_CACHE", str(cluster["root"] / "driver-cache"))
    with RayExecutor(cluster["address"]) as ex:
        assert ex.workers == 2
        paths = regress.suite_paths(ex, person="sagittal")
        nodes = {st.node for st in ex.stats}
        summary = ex.summary()
    assert set(paths) == set(regress.CASES) and all(p.is_file() for p in paths.values())
    assert len(nodes) == 2, summary  # host/node-id of each
    assert all(n.count("/") == 1 for n in nodes)
    assert "regress-suite: 6 tasks" in summary
    # the cluster runs Ray's default worker priority, nice 15 above ours (at most 19): the summary says so
    assert ex.worker_niceness == min(19, os.nice(0) + 15), summary
    assert f"ray workers ran at nice {ex.worker_niceness}, below this process's {os.nice(0)}" in summary
    assert paths["stop"].read_bytes() == regress._simulate_case("stop", "sagittal")  # the same bytes as here


def test_a_worker_killed_mid_task_is_retried(cluster: dict[str, Any], tmp_path: Path) -> None:
    markers = str(tmp_path)

    def crash_once(x: int) -> int:  # sent by value: the first try of every task kills its worker
        flag = Path(markers) / f"tried-{x}"
        if not flag.exists():
            flag.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        return 2 * x

    with RayExecutor(cluster["address"], max_retries=2) as ex:
        assert sorted(r for _, r in ex.map(crash_once, [1, 2, 3], kind="crashy")) == [2, 4, 6]
    never: Callable[[int], int] = crash_once
    with (
        RayExecutor(cluster["address"], max_retries=0) as ex,
        pytest.raises(ExotwinError, match="lost with its worker"),
    ):
        list(ex.map(never, [4], kind="crashy"))


class _StopAfterFirst(RayExecutor):
    """Interrupted (Ctrl-C) after the first finished task; the rest is cancelled."""

    def _run(self, fn: Any, tasks: list[Any], kind: str) -> Iterator[tuple[int, Any, str, float]]:
        for n, item in enumerate(super()._run(fn, tasks, kind)):
            if n == 1:
                raise KeyboardInterrupt
            yield item


def test_an_interrupted_cluster_build_resumes(cluster: dict[str, Any], local_reference: Path, tmp_path: Path) -> None:
    with _StopAfterFirst(cluster["address"]) as ex, pytest.raises(KeyboardInterrupt):
        build_dataset(tmp_path, **SMALL, executor=ex)
    assert not (tmp_path / "index.json").exists()
    with RayExecutor(cluster["address"]) as ex:
        build_dataset(tmp_path, **SMALL, executor=ex)
        assert len(ex.stats) == 1  # only the missing recording ran
    assert mcap_payloads(tmp_path) == mcap_payloads(local_reference)
    assert index_without_timing(tmp_path) == index_without_timing(local_reference)
