"""The data engine: egocentric trajectories in the sandbox, pair mining, labellers, balancing, dataset I/O.

Public surface::

    from lime_sim.data import MineConfig, mine, LimeDataset, validate_label, HELDOUT_TEMPLATES
"""

from lime_sim.data.balance import BalanceConfig, balance, examples_of
from lime_sim.data.dataset import LimeDataset, decode_jpeg, encode_jpeg
from lime_sim.data.mining import (
    MineConfig,
    finalize,
    load_external,
    mine,
    mine_external,
    mine_scene,
    select_pairs,
)
from lime_sim.data.pose import DisplacementFilter, RelativeMotion, motion_type, pose_summary
from lime_sim.data.schema import INTENT_KINDS, MOTION_TYPES, LabelError, PairLabel, validate_label
from lime_sim.data.trajectories import Trajectory, TrajectoryConfig
from lime_sim.language.intents import HELDOUT_TEMPLATES, TEMPLATES, Referent

__all__ = [
    "HELDOUT_TEMPLATES",
    "INTENT_KINDS",
    "MOTION_TYPES",
    "TEMPLATES",
    "BalanceConfig",
    "DisplacementFilter",
    "LabelError",
    "LimeDataset",
    "MineConfig",
    "PairLabel",
    "Referent",
    "RelativeMotion",
    "Trajectory",
    "TrajectoryConfig",
    "balance",
    "decode_jpeg",
    "encode_jpeg",
    "examples_of",
    "finalize",
    "load_external",
    "mine",
    "mine_external",
    "mine_scene",
    "motion_type",
    "pose_summary",
    "select_pairs",
    "validate_label",
]
