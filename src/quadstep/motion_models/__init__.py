"""Learned motion models of the black-box controller: dataset, fitting, numpy prediction.

    from quadstep.motion_models import MotionModelSet, read_dataset, write_dataset, make_samples
"""

from quadstep.motion_models.dataset import (COLUMNS, INPUT_COLUMNS, LABEL_COLUMNS, FootstepDataset,  # noqa: F401
                                            make_samples, read_dataset, write_dataset)
from quadstep.motion_models.model_set import MotionModelSet, MotionPrediction  # noqa: F401


def default_model_set_dir() -> str:
    """The model set the planner uses by default: the one learned from our controller
    surrogate (models/motion/surrogate), or, where it is missing, the real robot's."""
    import os

    from quadstep import resource_path
    for name in ("surrogate", "aliengo_real"):
        path = resource_path("models", "motion", name)
        if os.path.isdir(path):
            return path
    return resource_path("models", "motion", "surrogate")
