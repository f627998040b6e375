"""The executor switch: the same dataset bytes from every executor, interrupted jobs resume,
one-line errors for a missing Ray or an unreachable cluster, the time summary.

`mcap_payloads` (also used by tests/test_ray_cluster.py) reads recordings with the `mcap`
library's reader and keeps what must not change: topic, log time and message bytes (chunk
framing may differ between writers' runs, payloads may not).
"""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from exotwin.cli import main
from exotwin.errors import ConfigError, ExotwinError
from exotwin.jobs import executor as ex_mod
from exotwin.jobs.dataset import JOURNAL, build_dataset
from exotwin.jobs.executor import Executor, LocalExecutor, make_executor

SMALL: dict[str, Any] = {"subjects": 2, "minutes": 0.1, "tasks": ("walk-1.0",), "seed": 3, "person": "sagittal"}


def mcap_payloads(folder: Path) -> dict[str, list[tuple[str, int, bytes]]]:
    """file name -> [(topic, log_time ns, data)] of every recording under folder/recordings."""
    out = {}
    for path in sorted((folder / "recordings").glob("*.mcap")):
        with path.open("rb") as f:
            out[path.name] = [
                (ch.topic, msg.log_time, bytes(msg.data)) for _, ch, msg in make_reader(f).iter_messages()
            ]
    return out


def index_without_timing(folder: Path) -> dict[str, Any]:
    return json.loads((folder / "index.json").read_text())


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small dataset built in this process (local, jobs=1)."""
    out = tmp_path_factory.mktemp("ref")
    with LocalExecutor(1) as ex:
        build_dataset(out, **SMALL, executor=ex)
        assert "dataset: 2 tasks" in ex.summary()
    return out


def test_local_pool_writes_the_same_bytes(reference: Path, tmp_path: Path) -> None:
    with LocalExecutor(2) as ex:
        build_dataset(tmp_path, **SMALL, executor=ex)
        summary = ex.summary()
    ref = mcap_payloads(reference)
    assert len(ref) == 2 and all(len(v) > 100 for v in ref.values())
    assert mcap_payloads(tmp_path) == ref
    assert index_without_timing(tmp_path) == index_without_timing(reference)
    assert f"node {socket.gethostname()}: 2 tasks" in summary
    assert not (tmp_path / JOURNAL).exists()


class _Interrupted(Executor):
    """Runs tasks in this process and is interrupted (Ctrl-C) after `after` of them."""

    name = "interrupted"

    def __init__(self, after: int) -> None:
        super().__init__()
        self.after = after
        self.ran: list[Any] = []

    @property
    def workers(self) -> int:
        return 1

    def _run(self, fn: Callable[[Any], Any], tasks: list[Any], kind: str) -> Iterator[tuple[int, Any, str, float]]:
        for i, task in enumerate(tasks):
            if len(self.ran) == self.after:
                raise KeyboardInterrupt
            self.ran.append(task)
            yield i, fn(task), "here", 0.0


def test_an_interrupted_build_resumes_where_it_stopped(reference: Path, tmp_path: Path) -> None:
    first = _Interrupted(after=1)
    with pytest.raises(KeyboardInterrupt):
        build_dataset(tmp_path, **SMALL, executor=first)
    assert not (tmp_path / "index.json").exists()  # the index is written last
    assert len(list((tmp_path / "recordings").iterdir())) == 1  # one complete file, no temporary one
    assert len((tmp_path / JOURNAL).read_text().splitlines()) == 1
    second = _Interrupted(after=10)
    build_dataset(tmp_path, **SMALL, executor=second)
    assert [j.file for j in second.ran] == ["s002_walk-1.0.mcap"]  # only what was missing
    assert mcap_payloads(tmp_path) == mcap_payloads(reference)
    assert index_without_timing(tmp_path) == index_without_timing(reference)
    assert not (tmp_path / JOURNAL).exists()
    third = _Interrupted(after=0)
    build_dataset(tmp_path, **SMALL, executor=third)  # complete: nothing runs
    assert third.ran == []


def test_make_executor_reads_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ex_mod.ENV_EXECUTOR, raising=False)
    assert isinstance(make_executor(None, 3), LocalExecutor) and make_executor(None, 3).workers == 3
    monkeypatch.setenv(ex_mod.ENV_EXECUTOR, "local")
    assert isinstance(make_executor(), LocalExecutor)
    monkeypatch.setenv(ex_mod.ENV_EXECUTOR, "dask")
    with pytest.raises(ConfigError, match=r"unknown executor 'dask': use local or ray"):
        make_executor()


def test_ray_missing_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'exotwin\[ray\]'"):
        make_executor("ray", address="127.0.0.1:1")


def test_cli_ray_missing_is_one_line(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main(["dataset", "--out", str(tmp_path / "d"), "--executor", "ray", "--subjects", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "exotwin[ray]" in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_unreachable_address_fails_fast(tmp_path: Path, capsys) -> None:
    pytest.importorskip("ray")
    address = f"127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    code = main(["dataset", "--out", str(tmp_path / "d"), "--executor", "ray", "--ray-address", address])
    assert code == 2 and time.perf_counter() - t0 < 15
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and address in err and "ray start --head --port 6379" in err, err
    assert not (tmp_path / "d").exists()


def test_something_else_at_the_address_is_not_a_cluster() -> None:
    pytest.importorskip("ray")
    from exotwin.jobs.ray_executor import check_address

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)

    def answer() -> None:  # an HTTP/1 server: reads the request, answers and hangs up
        conn, _ = server.accept()
        with conn:
            conn.recv(64)
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    address = f"127.0.0.1:{server.getsockname()[1]}"
    try:
        with pytest.raises(ConfigError, match="something else listens there"):
            check_address(address, timeout_s=5)
    finally:
        server.close()
        thread.join(5)


def test_a_listener_that_never_answers_times_out() -> None:
    pytest.importorskip("ray")
    from exotwin.jobs.ray_executor import check_address

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)  # the kernel accepts the connection; nothing ever reads or answers
    address = f"127.0.0.1:{server.getsockname()[1]}"
    t0 = time.perf_counter()
    try:
        with pytest.raises(ConfigError, match=rf"no Ray cluster at {address} \(timed out\).*ray start --head"):
            check_address(address, timeout_s=0.5)
    finally:
        server.close()
    assert time.perf_counter() - t0 < 3


def test_bad_address_is_a_usage_error(tmp_path: Path) -> None:
    assert main(["dataset", "--out", str(tmp_path / "d"), "--executor", "ray", "--ray-address", "nowhere"]) == 2


def test_untested_ray_version_warns_once(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("ray")
    from exotwin.jobs import ray_executor

    monkeypatch.setattr(ray_executor, "_warned_version", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ray_executor._check_version("2.9.3")
        ray_executor._check_version("2.9.3")
        lo = ray_executor.TESTED_RAY[0]
        ray_executor._check_version(f"{lo[0]}.{lo[1]}.0")
    assert len(caught) == 1 and "outside the tested range" in str(caught[0].message)


def _fails(x: int) -> int:
    raise ConfigError(f"bad task {x}: fix it")


def test_a_task_error_reaches_the_caller_as_itself() -> None:
    with LocalExecutor(1) as ex, pytest.raises(ConfigError, match="bad task 0"):
        list(ex.map(_fails, [0, 1]))
    assert issubclass(ConfigError, ExotwinError)


def test_commands_accept_the_executor_options(monkeypatch: pytest.MonkeyPatch) -> None:
    from exotwin.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["regress", "zero", "--executor", "ray", "--ray-address", "10.0.0.7:6379", "--jobs", "2"])
    assert (args.executor, args.ray_address, args.jobs) == ("ray", "10.0.0.7:6379", 2)
    args = parser.parse_args(["dataset", "--out", "d", "--executor", "local", "--jobs", "3"])
    assert (args.executor, args.ray_address, args.jobs) == ("local", None, 3)
    # experiment: the options come before the name and reach the experiment's jobs through the environment
    seen = {}
    monkeypatch.setenv(ex_mod.ENV_EXECUTOR, "unset")
    monkeypatch.setenv(ex_mod.ENV_RAY_ADDRESS, "unset")

    def fake(name: str, argv: list[str]) -> None:
        seen.update(name=name, argv=list(argv), kind=os.environ[ex_mod.ENV_EXECUTOR],
                    address=os.environ[ex_mod.ENV_RAY_ADDRESS])  # fmt: skip

    monkeypatch.setattr("exotwin.experiments.run_experiment", fake)
    assert main(["experiment", "--executor", "ray", "--ray-address", "auto", "speeds", "--out", "x"]) == 0
    assert seen == {"name": "speeds", "argv": ["--out", "x"], "kind": "ray", "address": "auto"}
