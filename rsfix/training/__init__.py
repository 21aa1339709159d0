"""Training SUNet: the paper's losses (+ flow supervision), the trainer and DDP helpers."""

from rsfix.training.losses import LossWeights, VGG19Conv33, flow_supervision, load_vgg19_conv33, sunet_loss
from rsfix.training.trainer import TrainConfig, export_fp16, train

__all__ = [
    "LossWeights",
    "TrainConfig",
    "VGG19Conv33",
    "export_fp16",
    "flow_supervision",
    "load_vgg19_conv33",
    "sunet_loss",
    "train",
]
