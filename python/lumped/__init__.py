"""Tool tracking under a partially visible kinematic chain.

The Lumped Error particle filter of Richter, Lu, Orosco and Yip (IEEE T-RO
2021) from Python: the compiled core of the `lumped` Rust library, with
numpy arrays in and out.

    import lumped
    seq = lumped.read_sequence("psm_stationary_seed1.jsonl")
    tracker = lumped.Tracker(seq.header, mode="lumped-joints", seed=1)
    for i in range(len(seq)):
        tracker.step(**seq.frame(i))
    print(tracker.camera_from_end_effector)

Every error the package raises is a `LumpedError` (a `ValueError`):
`FormatError`, `SetupError`, `InputError`, `FrameRefused`.
"""

import numpy as _np

from ._lumped import (
    MAX_DETECTIONS,
    MAX_PARTICLES,
    MODES,
    SCENARIOS,
    Correction,
    Corrector,
    Diagnostics,
    FormatError,
    FrameRefused,
    InputError,
    LumpedError,
    Replay,
    Sequence,
    SetupError,
    Tracker,
    __version__,
    read_sequence,
    replay,
    replay_tools,
    share_shake,
    simulate,
    step_tools,
)

__all__ = [
    "MAX_DETECTIONS",
    "MAX_PARTICLES",
    "MODES",
    "SCENARIOS",
    "Correction",
    "Corrector",
    "Diagnostics",
    "FormatError",
    "FrameRefused",
    "InputError",
    "LumpedError",
    "Replay",
    "Sequence",
    "SetupError",
    "Tracker",
    "__version__",
    "converged_error",
    "pose_error",
    "read_sequence",
    "replay",
    "replay_tools",
    "share_shake",
    "simulate",
    "step_tools",
]


def pose_error(truth, estimate):
    """Position (mm) and orientation (deg) errors between 4x4 poses.

    Both arguments are (..., 4, 4) arrays; returns two arrays of shape
    (...,): the distance between the translations in millimetres and the
    angle of truth^-1 estimate in degrees (NaN where either pose is NaN).
    """
    t = _np.asarray(truth, dtype=_np.float64)
    e = _np.asarray(estimate, dtype=_np.float64)
    mm = 1e3 * _np.linalg.norm(t[..., :3, 3] - e[..., :3, 3], axis=-1)
    trace = _np.einsum("...ij,...ij->...", t[..., :3, :3], e[..., :3, :3])
    deg = _np.degrees(_np.arccos(_np.clip(0.5 * (trace - 1.0), -1.0, 1.0)))
    return mm, deg


def converged_error(truth, estimate, frames=slice(100, 140)):
    """Median position (mm) and orientation (deg) error over `frames`.

    The paper's and `lumped evaluate`'s converged figure: the median over
    frames 100-139 by default.
    """
    mm, deg = pose_error(_np.asarray(truth)[frames], _np.asarray(estimate)[frames])
    return float(_np.nanmedian(mm)), float(_np.nanmedian(deg))
