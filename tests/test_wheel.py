"""The wheel runs outside the source tree: built with ``python -m build``, installed into a fresh
venv, it carries the bundled scenarios and runs ``guidance-sim run`` and the demo.

The fresh venv has no pip and no packages of its own; a ``.pth`` file puts this environment's
site-packages after its own, so the dependencies are not downloaded again (a plain path in a
``.pth`` is not a site dir: the editable install's finder there is not run). The project itself
comes from the wheel: every command runs from an empty working directory without PYTHONPATH.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sil, pytest.mark.timeout(600)]

REPO = Path(__file__).resolve().parents[1]
SKIP = shutil.ignore_patterns(
    ".git", ".venv", "out", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis"
)


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout_s: float = 300.0) -> str:
    p = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s)
    assert p.returncode == 0, f"{argv} exited {p.returncode}:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p.stdout + p.stderr


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path, dict[str, str]]:
    """(venv, empty working directory, environment) with the freshly built wheel installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(REPO, src, symlinks=True, ignore=SKIP)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    build = [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(tmp / "dist")]
    _run(build, src, env)
    (wheel,) = (tmp / "dist").glob("seaguide-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for rel in ("thesis/02_head_on.toml", "challenge/crowded_crossing.toml"):
        assert f"guidance_service/scenarios/{rel}" in names
    assert "sil_vessel/harness/demo.py" in names and "guidance_service/sil_run.py" not in names

    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp, env)
    py = venv / "bin" / "python"
    where = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    purelib = Path(_run([str(py), "-c", where], tmp, env).strip())
    deps = sysconfig.get_paths()["purelib"]
    (purelib / "_seaguide_dependencies.pth").write_text(deps + "\n", encoding="utf-8")
    pip = [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", str(wheel)]
    _run(pip, tmp, env)
    cwd = tmp / "cwd"
    cwd.mkdir()
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return venv, cwd, env


def test_the_project_is_imported_from_the_venv_not_the_source_tree(installed):
    venv, cwd, env = installed
    code = (
        "import json, guidance_service, sil_vessel.harness.demo as d;"
        "from guidance_service.sim import bundled;"
        "print(json.dumps([guidance_service.__file__, d.__file__, bundled.set_members('thesis')]))"
    )
    gs, demo, thesis = json.loads(_run([str(venv / "bin" / "python"), "-c", code], cwd, env).splitlines()[-1])
    for f in (gs, demo):
        assert Path(f).resolve().is_relative_to(venv.resolve()), f
    assert len(thesis) == 8 and thesis[1] == "bundled:thesis/02_head_on.toml"


def test_guidance_sim_runs_a_bundled_thesis_scenario(installed):
    venv, cwd, env = installed
    out = cwd / "run"
    # nf: a run the evaluator passes in process, so guidance-sim exits 0 (its exit status includes it)
    argv = [str(venv / "bin" / "guidance-sim"), "run", "bundled:thesis/02_head_on.toml", "--method", "nf"]
    _run([*argv, "--no-plots", "--quiet", "--out", str(out)], cwd, env)
    (row,) = json.loads((out / "report.json").read_text(encoding="utf-8"))
    outcome = (row["scenario"], row["method"], row["reached"], row["collision"])
    assert outcome == ("02_head_on", "nf", True, False)

    from guidance_service.sim.report import run_summary  # the same run from the source tree
    from guidance_service.sim.scenario import load_scenario
    from guidance_service.sim.scenario_run import run_scenario

    here = run_summary(run_scenario(load_scenario(REPO / "scenarios" / "thesis" / "02_head_on.toml"), "nf"))
    for key in ("path_length_m", "travelled_m", "time_s", "min_clearance_m", "planner_steps", "waypoints"):
        assert row[key] == pytest.approx(here[key], abs=1e-9), key


def test_the_demo_runs_headless_from_the_wheel(installed):
    venv, cwd, env = installed
    out = cwd / "demo"
    argv = [str(venv / "bin" / "sil-demo"), "--no-dashboard", "--speedup", "20", "--out", str(out)]
    text = _run(argv, cwd, env)
    assert "reached yes, collision no, COLREGs" in text  # exit 0: reached, no collision
    assert (out / "report.json").is_file()
    daemon_logs = list((out / "logs").glob("*.daemon.log"))
    assert daemon_logs and "listening zenoh=tcp/127.0.0.1:" in daemon_logs[0].read_text(encoding="utf-8")
