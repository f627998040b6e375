"""Exit codes a script or an operator can rely on: SIGTERM is not a clean run."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from exotwin.io import read_recording


def test_sigterm_ends_run_with_its_own_exit_code_and_keeps_the_recording(tmp_path) -> None:
    out = tmp_path / "terminated.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "exotwin", "run", "--backend", "sim", "--person", "sagittal", "--model", "zero",
         "--duration", "3000", "--no-noise", "--quiet", "--record", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        partial = out.with_name(out.stem + ".partial.mcap")
        while not partial.exists() and time.monotonic() < deadline:  # the run has started recording
            time.sleep(0.1)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 4, stdout + stderr
    assert "terminated" in stdout
    rec = read_recording(out)  # a terminated run is a complete recording of what happened
    assert len(rec) > 100
