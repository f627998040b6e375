"""What a wheel carries: a user who `pip install`s exotwin (not editable) gets the MJCF models
and the C kernel's source, and the twin, the MJCF-identified parameters and the experiments
(results in ./exotwin-results outside a checkout) work from it."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_carries_models_and_kernel(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    (wheel,) = tmp_path.glob("exotwin-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for model in sorted(p.relative_to(ROOT / "models") for p in (ROOT / "models").rglob("*.xml")):
        assert f"exotwin/_models/{model.as_posix()}" in names, f"the wheel lacks models/{model}"
    assert "exotwin/estimate/_kernel.c" in names
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = (
        "import exotwin, exotwin.sim.scene as s\n"
        f"assert exotwin.__file__.startswith({str(site)!r}), exotwin.__file__\n"
        "from exotwin.dynamics import ExoParams\n"
        "from exotwin.sim import TwinConfig\n"
        "from exotwin.jobs.simulate import simulate\n"
        "assert abs(ExoParams.from_mjcf().inertia_kg_m2 - 0.0156) < 1e-6\n"
        "tr = simulate(TwinConfig(person='sagittal', duration_s=0.5), progress=False)\n"
        "from exotwin.experiments import EXPERIMENTS, run_experiment\n"
        "from exotwin.experiments._common import default_results_dir\n"
        "from exotwin.errors import ConfigError\n"
        "assert default_results_dir().name == 'exotwin-results', default_results_dir()\n"
        "try:\n"
        "    run_experiment('speeds', ['--no-such-flag'])\n"
        "except ConfigError as exc:\n"
        "    assert 'no-such-flag' in str(exc)\n"
        "else:\n"
        "    raise AssertionError('an unknown flag was ignored')\n"
        "print(len(tr.time_s))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site), "EXOTWIN_CACHE": str(tmp_path / "cache")}
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "51"
