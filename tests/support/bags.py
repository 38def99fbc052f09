"""Reading flights from bags: poses of two topics at their common stamps."""
from __future__ import annotations

import numpy as np

from collab_uav_tools.bag_reader import pose_series


def common_poses(bag, a: str, b: str, stamp: str = 'header'):
    """(t, positions of ``a``, positions of ``b``) at the stamps both topics have (to 1 us)."""
    ta, pa, _ = pose_series(bag, a, stamp=stamp)
    tb, pb, _ = pose_series(bag, b, stamp=stamp)
    t, ia, ib = np.intersect1d(np.round(ta, 6), np.round(tb, 6), return_indices=True)
    return t, pa[ia], pb[ib]
