"""Localization: particle filters and the models they are built from."""

from toponav.localization.field_scoring import FieldTable, likelihood_table, score_field
from toponav.localization.log_localize import (
    LogLocalization,
    LogLocalizeConfig,
    ScanFit,
    localize_log,
)
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer, OdometryMotion, ScanMeasurement
from toponav.localization.motion import motion_noise_std, odometry_delta, sample_motion_model_odometry
from toponav.localization.particle_filter import MotionModel, ParticleFilter, SensorModel
from toponav.localization.resampling import effective_sample_size, systematic_resample
from toponav.localization.scale_mcl import (
    ScaleMCL,
    ScaleMCLConfig,
    ScaleMeasurement,
    ScaleMemory,
    ScaleMotion,
    scale_scan,
    virtual_scales,
)
from toponav.localization.sensor_models import (
    SENSOR_MODELS,
    LikelihoodFieldConfig,
    LikelihoodFieldModel,
    ProductFieldConfig,
    ProductFieldModel,
    ScanModel,
    ScanObservation,
    scan_endpoints_base,
    subsample_beams,
)

__all__ = [
    "FieldTable",
    "MotionModel",
    "OdometryMotion",
    "ParticleFilter",
    "ScaleMeasurement",
    "ScaleMemory",
    "ScaleMotion",
    "ScanMeasurement",
    "ScanModel",
    "ScanObservation",
    "SensorModel",
    "likelihood_table",
    "score_field",
    "LogLocalization",
    "LogLocalizeConfig",
    "ProductFieldConfig",
    "ProductFieldModel",
    "ScanFit",
    "localize_log",
    "SENSOR_MODELS",
    "LikelihoodFieldConfig",
    "LikelihoodFieldModel",
    "MCLConfig",
    "MonteCarloLocalizer",
    "ScaleMCL",
    "ScaleMCLConfig",
    "effective_sample_size",
    "motion_noise_std",
    "odometry_delta",
    "sample_motion_model_odometry",
    "scale_scan",
    "scan_endpoints_base",
    "subsample_beams",
    "systematic_resample",
    "virtual_scales",
]
