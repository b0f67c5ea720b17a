"""Train an agent on a tracking env and write its run folder (see :mod:`.loop`)."""

from uav_track.training.config import PRESET_ENV, EnvConfig, TrainConfig, default_config
from uav_track.training.files import CHECKPOINT_FORMAT, RunLock, load_checkpoint, read_csv
from uav_track.training.loop import (
    EVAL_FIELDS,
    METRIC_FIELDS,
    WALL_CLOCK_FIELDS,
    LoadedRun,
    TrainResult,
    config_differences,
    evaluate_on_schedule,
    load_agent,
    load_run,
    make_env,
    make_training_agent,
    read_run_config,
    resume,
    train,
    train_and_reset,
    train_step,
)
from uav_track.training.presets import PRESET_TABLE, default_preset

PRESETS = PRESET_ENV  # preset name -> EnvConfig fields

__all__ = ["CHECKPOINT_FORMAT", "EVAL_FIELDS", "METRIC_FIELDS", "PRESETS", "PRESET_TABLE",
           "WALL_CLOCK_FIELDS", "default_preset",
           "EnvConfig", "LoadedRun", "RunLock", "TrainConfig", "TrainResult",
           "config_differences", "default_config", "evaluate_on_schedule", "load_agent",
           "load_checkpoint", "load_run", "make_env", "make_training_agent", "read_csv",
           "read_run_config", "resume", "train", "train_and_reset", "train_step"]
