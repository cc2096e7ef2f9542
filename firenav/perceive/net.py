"""The segmentation network: a small U-Net (Ronneberger et al., MICCAI 2015) sized for one CPU core.

The frame is folded space-to-depth (4 x 4 pixels per position), then two stride-2 stages (16 -> 8 -> 4 for a
64^2 frame) and a decoder that upsamples (nearest) and fuses each skip with one 3x3 convolution; the head
predicts every pixel of each 4 x 4 block. No batch norm (see `_cbr`): a frame costs only convolutions and
ReLUs. Built from scratch (no pretrained weights: thermal frames look nothing like ImageNet).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn
from torch.nn import functional as F

ARCH = "unet-s2d-1"
"""Architecture id stored with the weights: a file with another id is refused."""


def _cbr(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    # no batch norm: on one CPU core it cost more than the convolutions of this shallow net (profiled), and
    # 8 convolutions with He initialisation train well without it
    conv = nn.Conv2d(cin, cout, 3, stride=stride, padding=1)
    nn.init.kaiming_normal_(conv.weight, nonlinearity="relu")
    nn.init.zeros_(conv.bias)
    return nn.Sequential(conv, nn.ReLU(inplace=True))


class SmallUNet(nn.Module):
    """Per-pixel class logits [N, classes, H, W] of frames [N, in_channels, H, W] (H, W divisible by 16).

    The frame is first folded space-to-depth (`pixel_unshuffle`, 4 x 4 pixels per position), so every
    convolution runs at 1/16 of the pixels; the head predicts the 16 pixels of each block from the decoder's
    features and the block's own raw pixels, and unfolds them (`pixel_shuffle`). This keeps a 64^2 frame at
    about 10 MFLOP while every pixel still gets its own label (thin door lintels and stair edges survive).
    """

    FOLD = 4

    def __init__(self, in_channels: int = 1, classes: int = 11, width: int = 16) -> None:
        super().__init__()
        if in_channels < 1 or classes < 2 or width < 1:
            raise ValueError(
                f"SmallUNet: need in_channels >= 1, classes >= 2, width >= 1; got {in_channels}, {classes}, {width}"
            )
        self.in_channels, self.classes, self.width = int(in_channels), int(classes), int(width)
        c, f2 = self.width, self.FOLD**2
        cin = in_channels * f2
        self.e1 = nn.Sequential(_cbr(cin, c), _cbr(c, c))
        self.e2 = nn.Sequential(_cbr(c, 2 * c, 2), _cbr(2 * c, 2 * c))
        self.e3 = nn.Sequential(_cbr(2 * c, 2 * c, 2), _cbr(2 * c, 2 * c))
        self.d2 = _cbr(4 * c, 2 * c)
        self.d1 = _cbr(3 * c, c)
        self.head = nn.Conv2d(c + cin, classes * f2, 1)

    def config(self) -> dict[str, Any]:
        return {"arch": ARCH, "in_channels": self.in_channels, "classes": self.classes, "width": self.width}

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """The bottleneck features [N, 2 * width, H / 16, W / 16] (the encoder a backbone would reuse)."""
        return self.e3(self.e2(self.e1(F.pixel_unshuffle(x, self.FOLD))))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = F.pixel_unshuffle(x, self.FOLD)
        s1 = self.e1(z)
        s2 = self.e2(s1)
        b = self.e3(s2)
        y = self.d2(torch.cat([F.interpolate(b, scale_factor=2.0, mode="nearest"), s2], 1))
        y = self.d1(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), s1], 1))
        return F.pixel_shuffle(self.head(torch.cat([y, z], 1)), self.FOLD)


def build(config: dict[str, Any]) -> SmallUNet:
    """The network described by `config` (SmallUNet.config() output); ValueError naming a bad field."""
    got = config.get("arch") if isinstance(config, dict) else config
    if got != ARCH:
        raise ValueError(f"segmenter architecture must be {ARCH!r}, got {got!r}")
    try:
        return SmallUNet(int(config["in_channels"]), int(config["classes"]), int(config["width"]))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"segmenter config: missing or bad field {exc}") from None


def fuse_for_inference(model: SmallUNet) -> nn.Module:
    """A frozen copy of `model` for inference: eval mode, no gradients, channels-last weights (oneDNN's fast
    layout on CPU: 3x the NCHW speed of these small convolutions, measured)."""
    import copy

    m = copy.deepcopy(model).eval()
    for p in m.parameters():
        p.requires_grad_(False)
    return m.to(memory_format=torch.channels_last)


def predict_labels(model: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """uint8 labels [N, H, W] of `model` (a SmallUNet or its fused copy) on x [N, C, H, W].

    torch's argmax over a non-innermost axis is slow on CPU (it dominated the frame time), so the head's output
    is read pixel-major ([N, h, w, classes, 16] after a channels-last permute) and reduced over the classes
    with elementwise maxima before the 4 x 4 blocks are unfolded.
    """
    f = SmallUNet.FOLD
    z = F.pixel_unshuffle(x, f)
    s1 = model.e1(z)
    s2 = model.e2(s1)
    b = model.e3(s2)
    y = model.d2(torch.cat([F.interpolate(b, scale_factor=2.0, mode="nearest"), s2], 1))
    y = model.d1(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), s1], 1))
    logits = model.head(torch.cat([y, z], 1))
    n, ch, h, w = logits.shape
    k = ch // (f * f)
    lg = logits.permute(0, 2, 3, 1).contiguous().view(n, h, w, k, f * f)  # free for a channels-last tensor
    best = lg[:, :, :, 0].clone()
    lab = torch.zeros(best.shape, dtype=torch.uint8)
    for c in range(1, k):
        cur = lg[:, :, :, c]
        better = cur > best
        best = torch.maximum(best, cur)
        lab.masked_fill_(better, c)
    # lab [N, h, w, f*f]: block offset (i, j) = divmod(slot, f) -> pixel (f * row + i, f * col + j)
    return lab.view(n, h, w, f, f).permute(0, 1, 3, 2, 4).reshape(n, h * f, w * f)
