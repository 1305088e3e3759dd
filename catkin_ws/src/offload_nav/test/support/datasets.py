"""The real 2D SLAM datasets (ACES, fr079 with their .relations) the tests read: the package's data/slam,
or ``$OFFLOAD_NAV_DATASETS`` (see :func:`offload_nav.core.paths.slam_datasets`)."""
from offload_nav.core.paths import slam_datasets

__all__ = ["slam_datasets"]
