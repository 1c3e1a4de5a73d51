"""Pose-dependent reference model, arbitration and still/moving fusion (numpy only, no I/O)."""

from capskin.model.bank import ModelStep, PoseModelBank
from capskin.model.config import FusionConfig, ModelConfig, configs_from_mapping

__all__ = ["FusionConfig", "ModelConfig", "ModelStep", "PoseModelBank", "configs_from_mapping"]
