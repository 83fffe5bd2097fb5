"""Small convolutional building blocks (torch)."""

from __future__ import annotations

from torch import nn

__all__ = ["conv_block"]


def conv_block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    """Two 3x3 conv -> batch-norm -> ReLU layers; the first may stride.

    >>> import torch
    >>> conv_block(3, 8, stride=2)(torch.zeros(1, 3, 16, 16)).shape
    torch.Size([1, 8, 8, 8])
    """
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )
