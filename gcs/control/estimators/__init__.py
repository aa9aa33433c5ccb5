"""Disturbance estimators F̂_d (u_d = −F̂_d), one small module each.

Each module registers its ``[estimator] kind`` with gcs.control.plugins.register_estimator; the
registry discovers the modules of this package, so adding one needs no edit here.
"""

from gcs.control.estimators.adaptive import AdaptiveEstimator
from gcs.control.estimators.base import INPUT_MODELS, DisturbanceEstimator, InputModel, NoEstimator, StepContext, UplinkDelay
from gcs.control.estimators.do import DisturbanceObserver
from gcs.control.estimators.eso import ExtendedStateObserver

__all__ = ["INPUT_MODELS", "UplinkDelay", "AdaptiveEstimator", "DisturbanceEstimator", "DisturbanceObserver",
           "ExtendedStateObserver", "InputModel", "NoEstimator", "StepContext"]
