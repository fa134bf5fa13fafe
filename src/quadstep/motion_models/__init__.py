"""Learned motion models of the black-box controller: dataset, fitting, numpy prediction.

    from quadstep.motion_models import MotionModelSet, read_dataset, write_dataset, make_samples
"""

from quadstep.motion_models.dataset import (COLUMNS, INPUT_COLUMNS, LABEL_COLUMNS, FootstepDataset,  # noqa: F401
                                            make_samples, read_dataset, write_dataset)
from quadstep.motion_models.model_set import MotionModelSet, MotionPrediction  # noqa: F401
