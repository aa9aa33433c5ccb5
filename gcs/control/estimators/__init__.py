"""Disturbance estimators F̂_d (u_d = −F̂_d), one small file each, and their registry.

ESTIMATORS maps the ``[estimator] kind`` of a controller config to the class.
"""

from gcs.control.estimators.adaptive import AdaptiveEstimator
from gcs.control.estimators.base import INPUT_MODELS, DisturbanceEstimator, InputModel, NoEstimator, StepContext, UplinkDelay
from gcs.control.estimators.do import DisturbanceObserver
from gcs.control.estimators.eso import ExtendedStateObserver

ESTIMATORS: dict[str, type[DisturbanceEstimator]] = {
    "none": NoEstimator,
    "do": DisturbanceObserver,
    "eso": ExtendedStateObserver,
    "adaptive": AdaptiveEstimator,
}

__all__ = ["ESTIMATORS", "INPUT_MODELS", "UplinkDelay", "AdaptiveEstimator", "DisturbanceEstimator", "DisturbanceObserver",
           "ExtendedStateObserver", "InputModel", "NoEstimator", "StepContext"]
