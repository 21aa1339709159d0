"""SUNet network modules and checkpoint handling."""

from rsfix.model.sunet import ARCH_VERSION, SUNet, SUNetOutput

__all__ = ["ARCH_VERSION", "SUNet", "SUNetOutput"]
