"""The ramp detector network: a compact U-Net with CenterNet-style heads.

One encoder-decoder over the BEV bands predicts, at ``out_stride`` of the input:

- ``mask``: logit that a pixel belongs to a ramp (center ramp + warning surface + flares,
  codes 120-123);
- ``heat``: logit of a Gaussian heatmap peaked at each ramp box centre (CenterNet);
- ``size``: log box width and height in metres at the centre pixels.

Boxes are read from the mask components (split by heatmap peaks) or from the
centre + size heads; :mod:`rampgis.detect.decode` does both.

Examples
--------
>>> import torch
>>> net = RampNet(**DEFAULT_CONFIG)
>>> out = net(torch.zeros(1, 3, 128, 128))
>>> {k: tuple(v.shape) for k, v in out.items()}
{'mask': (1, 1, 64, 64), 'heat': (1, 1, 64, 64), 'size': (1, 2, 64, 64)}
"""

from __future__ import annotations

import torch
from torch import nn

from rampgis.models.blocks import conv_block

__all__ = ["DEFAULT_CONFIG", "RampNet", "build_model"]

DEFAULT_CONFIG: dict = {
    "in_channels": 3,
    "widths": [16, 32, 48, 64],
    "out_stride": 2,
    "pixel_size_m": 0.2,
    "patch_px": 128,
    "bands": ["intensity", "height", "density"],
}
"""Constructor arguments (plus the input convention) of the shipped detector."""

_INPUT_KEYS = ("pixel_size_m", "patch_px", "bands")




class RampNet(nn.Module):
    """U-Net encoder-decoder with mask, heatmap and size heads.

    Parameters
    ----------
    in_channels
        Number of input bands (uint8 bands scaled to [0, 1]).
    widths
        Channels per encoder level; level *k* works at stride ``2**k``.
    out_stride
        Stride of the head outputs (a power of two, at most ``2**(len(widths)-1)``).
    pixel_size_m, patch_px, bands
        Input convention, stored with the weights; unused by the network itself.
    """

    def __init__(
        self,
        in_channels: int = 3,
        widths: list[int] | tuple[int, ...] = (16, 32, 48, 64),
        out_stride: int = 2,
        pixel_size_m: float = 0.2,
        patch_px: int = 128,
        bands: list[str] | tuple[str, ...] = ("intensity", "height", "density"),
    ) -> None:
        super().__init__()
        widths = [int(w) for w in widths]
        n_up = len(widths) - 1 - (int(out_stride).bit_length() - 1)
        if out_stride < 1 or out_stride & (out_stride - 1) or n_up < 0:
            raise ValueError(
                f"out_stride {out_stride} must be a power of two <= 2**{len(widths) - 1}"
            )
        self.out_stride = int(out_stride)
        self.down = nn.ModuleList(
            [conv_block(in_channels, widths[0])]
            + [conv_block(widths[k - 1], widths[k], stride=2) for k in range(1, len(widths))]
        )
        self.up = nn.ModuleList()
        for k in range(len(widths) - 1, len(widths) - 1 - n_up, -1):
            self.up.append(conv_block(widths[k] + widths[k - 1], widths[k - 1]))
        c = widths[len(widths) - 1 - n_up]
        self.neck = nn.Sequential(nn.Conv2d(c, c, 3, padding=1), nn.ReLU(inplace=True))
        self.mask = nn.Conv2d(c, 1, 1)
        self.heat = nn.Conv2d(c, 1, 1)
        self.size = nn.Conv2d(c, 2, 1)
        nn.init.constant_(self.heat.bias, -2.19)  # CenterNet prior: sigmoid(b) = 0.1
        nn.init.constant_(self.mask.bias, -2.19)
        nn.init.constant_(self.size.bias, 1.0)  # exp(1) ~ 2.7 m, a typical ramp box edge

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """Head outputs (logits, log sizes) at ``out_stride``."""
        skips = []
        for block in self.down:
            x = block(x)
            skips.append(x)
        x = skips.pop()
        for block in self.up:
            skip = skips.pop()
            x = nn.functional.interpolate(x, size=skip.shape[-2:], mode="nearest")
            x = block(torch.cat([x, skip], dim=1))
        x = self.neck(x)
        return {"mask": self.mask(x), "heat": self.heat(x), "size": self.size(x)}


def build_model(config: dict | None = None) -> RampNet:
    """A :class:`RampNet` from a plain config dict (unknown keys are an error)."""
    cfg = dict(DEFAULT_CONFIG if config is None else config)
    known = {"in_channels", "widths", "out_stride", *_INPUT_KEYS}
    extra = set(cfg) - known
    if extra:
        raise ValueError(f"unknown detector config keys: {sorted(extra)}")
    return RampNet(**cfg)
