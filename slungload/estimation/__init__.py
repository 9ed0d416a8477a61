"""State estimators between the sensors and the controllers.

Every kind is built one way, ``Estimator(model, control_dt_s, noise, options)`` with the
nominal `PlantParams`, the control period (s), the `SensorNoise` it is tuned for and a
frozen ``<Kind>Options``; ``UKFOptions.kalman`` nests the Kalman filter's options. Kind
"ekf" also identifies the cable length and the load mass (``Estimate.identified``).
"""

from slungload.estimation.base import Estimate, Estimator, EstimatorBase
from slungload.estimation.ekf import EKFEstimator, EKFOptions
from slungload.estimation.kalman import KalmanEstimator, KalmanOptions
from slungload.estimation.passthrough import PassThroughEstimator, PassThroughOptions
from slungload.estimation.registry import (
    ESTIMATORS,
    EstimatorContext,
    EstimatorKind,
    check_estimator_kind,
    estimator_kinds,
    make_estimator,
    register_estimator,
)
from slungload.estimation.ukf import UKFEstimator, UKFOptions

__all__ = [
    "ESTIMATORS", "EKFEstimator", "EKFOptions",
    "Estimate", "Estimator", "EstimatorBase", "EstimatorContext", "EstimatorKind", "KalmanEstimator", "KalmanOptions",
    "PassThroughEstimator", "PassThroughOptions",
    "UKFEstimator", "UKFOptions", "check_estimator_kind", "estimator_kinds", "make_estimator", "register_estimator",
]
