"""A standard ``colcon build`` (no ``--symlink-install``) runs from its install space alone.

One build of the four packages per module, into a temporary folder, with the environment tools/bootstrap.sh
uses; every command then runs from a folder outside the source tree with only that install's ``setup.bash``
sourced, so nothing is read from the checkout: scenarios and profiles come from ``share/ccc_ros`` through the
ament index and outputs go under the current directory.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import REPO, ccc, unique_domain_id

pytestmark = pytest.mark.graph

VENV = Path(os.environ.get("VIRTUAL_ENV") or sys.prefix)
# The summary fields the physics decides: a lockstep run is deterministic, so two builds give them to the bit.
PHYSICS = ("duration_s", "collision", "min_gap_m", "min_gap_all_m", "tracking_rms_gap_m", "tracking_rms_speed_mps",
           "speed_amplification", "torque_min_nm", "torque_max_nm", "brake_max_n", "gear_shifts", "fallback_steps",
           "channel")


def _clean_env(**extra: str) -> dict:
    """The bootstrap's build environment, and nothing of the test process's workspace (no PYTHONPATH, no
    AMENT_PREFIX_PATH entry of the source tree's install)."""
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": f"{VENV / 'bin'}:/usr/bin:/bin",
           "VIRTUAL_ENV": str(VENV), "AMENT_PREFIX_PATH": str(VENV), "LANG": "C.UTF-8",
           "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "MPLBACKEND": "Agg"}
    if "TMPDIR" in os.environ:
        env["TMPDIR"] = os.environ["TMPDIR"]
    env.update(extra)
    return env


# The interfaces come from an underlay, as on a Jazzy machine where they are built (or installed) once and the
# packages that use them are built on top: the workspace's own ccc_msgs prefix. Building ccc_msgs again here (a
# cmake/rosidl package) took 75-85 s of the suite's time under load and is not what this test is about.
UNDERLAY = REPO / "install" / "ccc_msgs"


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """``colcon build`` of ccc_ros, sim_node and ccc_studies, on the ccc_msgs underlay, into a temporary
    build/install/log."""
    assert (UNDERLAY / "share" / "ccc_msgs" / "package.bash").exists(), "run 'make' first: no ccc_msgs underlay"
    base = tmp_path_factory.mktemp("colcon")
    cmd = [str(VENV / "bin" / "colcon"), "--log-base", str(base / "log"), "build",
           "--base-paths", str(REPO / "ccc_ros"), str(REPO / "sim_node"), str(REPO / "ccc_studies"),
           "--build-base", str(base / "build"), "--install-base", str(base / "install"),
           "--metas", str(REPO / "colcon.meta"), "--packages-select", "ccc_ros", "sim_node", "ccc_studies",
           "--event-handlers", "console_cohesion-", "summary-", "status-", "terminal_title-"]
    proc = subprocess.run(cmd, cwd=base, env=_clean_env(AMENT_PREFIX_PATH=f"{UNDERLAY}:{VENV}"),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return base / "install"


def _in_install(install: Path, cwd: Path, *argv: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """``argv`` with only the ccc_msgs underlay and ``install``'s setup.bash sourced, run in ``cwd``."""
    script = 'set +u; . "$1/share/ccc_msgs/package.bash"; . "$0/setup.bash"; shift; exec "$@"'
    return subprocess.run(["bash", "-c", script, str(install), str(UNDERLAY), *argv], cwd=cwd, env=_clean_env(),
                          capture_output=True, text=True, timeout=timeout)


def _outside(tmp_path: Path) -> Path:
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    assert REPO.resolve() not in cwd.resolve().parents
    return cwd


def test_install_holds_the_data_and_reads_none_of_the_sources(install, tmp_path):
    """Every scenario and profile is copied (not linked) to share/ccc_ros, and the installed modules use them."""
    share = install / "ccc_ros" / "share" / "ccc_ros"
    for pattern in ("scenarios/*.yaml", "bags/profiles/*"):
        shipped = sorted(p.relative_to(REPO) for p in REPO.glob(pattern))
        assert shipped, pattern
        assert sorted(p.relative_to(share) for p in share.glob(pattern)) == shipped
        for rel in shipped:
            assert not (share / rel).is_symlink() and (share / rel).read_bytes() == (REPO / rel).read_bytes()
    code = ("import json, ccc_ros, ccc_ros.paths as p, sim_node, ccc_studies\n"
            "from ccc_ros.network import load_network\n"
            "nets = {s.name: len(load_network(s).vehicles) for s in sorted((p.data_root() / 'scenarios').glob('*'))}\n"
            "print(json.dumps({'ccc_ros': ccc_ros.__file__, 'sim_node': sim_node.__file__,"
            " 'ccc_studies': ccc_studies.__file__, 'root': str(p.data_root()),"
            " 'checkout': p.source_checkout(), 'nets': nets}))")
    proc = _in_install(install, _outside(tmp_path), "python", "-c", code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = json.loads(proc.stdout)
    assert got["checkout"] is None and Path(got["root"]) == share
    for module in ("ccc_ros", "sim_node", "ccc_studies"):
        assert Path(got[module]).is_relative_to(install), got[module]
    # every shipped scenario loads from the install, its ../bags/profiles/... CSV included
    assert sorted(got["nets"]) == sorted(p.name for p in REPO.glob("scenarios/*.yaml"))
    assert got["nets"]["default.yaml"] == 4 and got["nets"]["chain41.yaml"] == 41


def test_version_is_the_package_version(install, tmp_path):
    """``ccc --version`` prints package.xml's version, installed and from the checkout."""
    import re
    version = re.search(r"<version>([^<]+)</version>", (REPO / "ccc_ros" / "package.xml").read_text()).group(1)
    exe = install / "ccc_ros" / "lib" / "ccc_ros" / "ccc"
    proc = _in_install(install, _outside(tmp_path), str(exe), "--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"ccc {version}"
    assert ccc("--version").stdout.strip() == f"ccc {version}"


def test_run_from_the_install_equals_the_symlink_build(install, tmp_path):
    """``ccc run --duration 20`` from outside the source tree: the shipped default scenario, the run folder under
    the current directory, and the physics of the source tree's (symlink-install) run to the bit."""
    cwd = _outside(tmp_path)
    exe = install / "ccc_ros" / "lib" / "ccc_ros" / "ccc"
    proc = _in_install(install, cwd, str(exe), "run", "--duration", "20", "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-2000:]
    runs = list((cwd / "bags" / "runs").glob("*_default"))
    assert len(runs) == 1, list(cwd.rglob("*"))[:20]
    installed = json.loads((runs[0] / "summary.json").read_text())
    assert Path(installed["scenario"]) == install / "ccc_ros" / "share" / "ccc_ros" / "scenarios" / "default.yaml"
    assert (runs[0] / "metadata.yaml").is_file()

    proc = ccc("run", str(REPO / "scenarios" / "default.yaml"), "--duration", "20", "--bag", str(tmp_path / "src"),
               "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-2000:]
    source = json.loads((tmp_path / "src" / "summary.json").read_text())

    for summary in (installed, source):
        assert summary["completed"] and summary["lockstep"]["exact"], summary["lockstep"]
    assert installed["duration_s"] == pytest.approx(20.0, abs=0.05)
    assert {k: installed[k] for k in PHYSICS} == {k: source[k] for k in PHYSICS}
