"""Where the real 2D SLAM datasets are (ACES, fr079 with their .relations): ``$OFFLOAD_NAV_DATASETS``, else
``shared/datasets/slam`` beside the clone (CI puts a copy of shared/ there), found from this file so the
tests work from any working directory."""
import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[4]        # test/ -> offload_nav/ -> src/ -> catkin_ws/ -> the clone
DEFAULT = REPO.parent / "shared" / "datasets" / "slam"


def slam_datasets() -> Path:
    """The datasets folder; FileNotFoundError naming where it was looked for."""
    env = os.environ.get("OFFLOAD_NAV_DATASETS")
    path = Path(env) if env else DEFAULT
    if not (path / "aces" / "aces.clf.bz2").is_file():
        how = f"$OFFLOAD_NAV_DATASETS={env}" if env else f"{DEFAULT} (beside the clone {REPO})"
        raise FileNotFoundError(f"no SLAM datasets at {how}: expected aces/aces.clf.bz2 there; set "
                                "OFFLOAD_NAV_DATASETS to the folder holding aces/ and fr079/")
    return path
