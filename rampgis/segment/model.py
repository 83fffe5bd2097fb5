"""The segmenter network: a compact U-Net encoder-decoder with one mask head per component.

The paper fed one image encoding to six independent SAM mask decoders, one per
component. Here a small U-Net (strided stem, three down / up stages, batch norm, ReLU)
is shared, and :class:`ComponentHead` -- an independent two-layer conv head per
component code 120..125 -- turns its features into one logit map each. The shipped
model takes the 256-pixel ramp image reduced to 128 x 128 (what one CPU core trains in
half an hour); its strided stem halves that again, and the logits are upsampled back to
the input size (inference then upsamples them to 256 to label points).

Constructor arguments are plain JSON values (:func:`build_segmenter` rebuilds the net
from the ``config`` stored with the weights).

>>> net = build_segmenter({"in_channels": 3, "base": 8})
>>> import torch
>>> net(torch.zeros(2, 3, 64, 64)).shape
torch.Size([2, 6, 64, 64])
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from rampgis.models.blocks import conv_block
from rampgis.ramp import RAMP_CODES

__all__ = ["ComponentHead", "RampSegmenter", "build_segmenter", "DEFAULT_CONFIG"]

#: Constructor arguments of the shipped model.
DEFAULT_CONFIG: dict = {"in_channels": 3, "base": 16, "head_channels": 16, "stem_stride": 2,
                        "input_px": 128, "codes": list(RAMP_CODES)}




class ComponentHead(nn.Module):
    """One component's mask decoder: 3x3 conv, BN, ReLU, 1x1 conv to a logit map."""

    def __init__(self, cin: int, hidden: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(cin, hidden, 3, padding=1, bias=False),
            nn.BatchNorm2d(hidden),
            nn.ReLU(inplace=True),
            nn.Conv2d(hidden, 1, 1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)


class RampSegmenter(nn.Module):
    """U-Net encoder/decoder shared by one :class:`ComponentHead` per component.

    Parameters
    ----------
    in_channels
        Image channels (3: intensity, detrended height, coverage).
    base
        Channels of the first stage; stages use base, 2 base, 4 base, 8 base.
    head_channels
        Hidden channels of each component head.
    stem_stride
        Stride of the first block (2: the heavy layers run at half the input size).
    input_px
        Side of the images the net was trained on (inference resizes to it); not used
        by the layers themselves, which accept any size divisible by 16.
    codes
        Component codes, one head each, in output order.
    """

    def __init__(self, in_channels: int = 3, base: int = 16, head_channels: int = 16,
                 stem_stride: int = 2, input_px: int = 128,
                 codes: list[int] | tuple[int, ...] = RAMP_CODES) -> None:
        super().__init__()
        b = base
        self.codes = [int(c) for c in codes]
        self.input_px = int(input_px)
        self.stem = conv_block(in_channels, b, stride=stem_stride)
        self.down1 = conv_block(b, 2 * b, stride=2)
        self.down2 = conv_block(2 * b, 4 * b, stride=2)
        self.down3 = conv_block(4 * b, 8 * b, stride=2)
        self.up2 = conv_block(8 * b + 4 * b, 4 * b)
        self.up1 = conv_block(4 * b + 2 * b, 2 * b)
        self.up0 = conv_block(2 * b + b, 2 * b)
        self.heads = nn.ModuleList(ComponentHead(2 * b, head_channels) for _ in self.codes)

    @staticmethod
    def _up(x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return torch.cat([x, skip], dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, len(codes), H, W)`` of an image batch ``(N, C, H, W)``."""
        size = x.shape[-2:]
        s0 = self.stem(x)
        s1 = self.down1(s0)
        s2 = self.down2(s1)
        s3 = self.down3(s2)
        y = self.up2(self._up(s3, s2))
        y = self.up1(self._up(y, s1))
        y = self.up0(self._up(y, s0))
        logits = torch.cat([head(y) for head in self.heads], dim=1)
        return F.interpolate(logits, size=size, mode="bilinear", align_corners=False)


def build_segmenter(config: dict | None = None) -> RampSegmenter:
    """A :class:`RampSegmenter` from a plain config dict (defaults: :data:`DEFAULT_CONFIG`)."""
    cfg = {**DEFAULT_CONFIG, **(config or {})}
    return RampSegmenter(in_channels=int(cfg["in_channels"]), base=int(cfg["base"]),
                         head_channels=int(cfg["head_channels"]),
                         stem_stride=int(cfg["stem_stride"]), input_px=int(cfg["input_px"]),
                         codes=list(cfg["codes"]))
