"""The package files as ROS's own tools judge them: catkin_lint -W2 finds nothing, every launch file passes
roslaunch's checker with every arg at its default, and the installed scripts are the scripts/ folder."""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((PKG / "launch").glob("*.launch"))


@pytest.mark.skipif(shutil.which("catkin_lint") is None,
                    reason="catkin_lint not installed (Debian's catkin-lint; make setup installs it)")
def test_catkin_lint_w2_reports_nothing():
    out = subprocess.run(["catkin_lint", "-W2", "--quiet", str(PKG)], capture_output=True, text=True, timeout=120)
    findings = [line for line in (out.stdout + out.stderr).splitlines()
                if line.startswith("offload_nav:")]
    assert out.returncode == 0 and not findings, "catkin_lint -W2:\n" + (out.stdout + out.stderr)


@pytest.mark.parametrize("launch", LAUNCH_FILES, ids=[p.name for p in LAUNCH_FILES])
def test_launch_file_passes_roslaunchs_checker(launch):
    rlutil = pytest.importorskip("roslaunch.rlutil", reason="needs Debian's python3-roslaunch")
    if shutil.which("rospack") is None:
        pytest.skip("needs the ROS tools on PATH (make test)")
    # roslaunch-check resolves $(find ...) and every node's package and executable, args at their defaults;
    # an arg with no default is one the user must give (the bag to play): only those go unset
    required = sorted(re.findall(r'<arg\s+name="([^"]+)"(?![^>]*\b(?:default|value)=)[^>]*>', launch.read_text()))
    assert required == REQUIRED_ARGS.get(launch.name, []), f"{launch.name}: args without a default: {required}"
    error = rlutil.check_roslaunch(str(launch), use_test_depends=True, ignore_unset_args=bool(required))
    assert error is None, f"{launch.name}: {error}"


REQUIRED_ARGS = {"slam_log.launch": ["bag"], "slam_log_play.launch": ["bag"]}   # a real log converted by log2bag: nothing to default to


def test_every_launch_arg_is_documented():
    """A user reads `roslaunch --ros-args offload_nav X.launch`: each arg a user may set says what it is."""
    missing = []
    for launch in LAUNCH_FILES:
        for m in re.finditer(r"<arg\s+([^>]*?)/?>", launch.read_text()):
            attrs = m.group(1)
            if " value=" in f" {attrs}":          # a computed arg, not a knob
                continue
            name = re.search(r'name="([^"]+)"', attrs).group(1)
            if "doc=" not in attrs and name not in SELF_EXPLAINING:
                missing.append(f"{launch.name}: {name}")
    assert not missing, "args without doc=: " + ", ".join(missing)


SELF_EXPLAINING = {"rviz", "real_time_factor", "slam_method", "beams"}


def test_installed_scripts_are_the_scripts_folder():
    listed = re.search(r"catkin_install_python\(PROGRAMS(.*?)DESTINATION", (PKG / "CMakeLists.txt").read_text(), re.S)
    assert listed, "CMakeLists.txt: no catkin_install_python(PROGRAMS ...)"
    installed = listed.group(1).split()
    on_disk = sorted(f"scripts/{p.name}" for p in (PKG / "scripts").iterdir() if p.is_file())
    assert installed == on_disk, f"CMakeLists.txt installs {installed}; scripts/ holds {on_disk}"


def test_the_slam_datasets_ship_with_the_package(monkeypatch, tmp_path):
    from offload_nav.core.paths import DATASETS_ENV, slam_datasets
    monkeypatch.delenv(DATASETS_ENV, raising=False)
    data = slam_datasets()
    assert data == PKG / "data" / "slam"
    for name in ("aces", "fr079"):
        assert (data / name / f"{name}.clf.bz2").stat().st_size > 100_000
        assert len((data / name / f"{name}.relations").read_text().splitlines()) > 1000
    assert "Creative Commons" in (data / "LICENSE.CC-BY-3.0").read_text()
    # the override wins, and a folder without the logs is named in the error
    monkeypatch.setenv(DATASETS_ENV, str(tmp_path))
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        slam_datasets()
