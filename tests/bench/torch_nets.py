"""PyTorch peers of the Burn networks that more than one benchmark times:
the U-Net of train/src/nets/unet.rs (SR-Net, DM-Net) and the frozen VGG16
features of the perceptual loss. Imports torch: import this module inside
the benchmark's torch worker, not at the top of a script."""

import torch
import torch.nn as nn
import torch.nn.functional as F


def double_conv(cin, cmid, cout, momentum=0.1):
    return nn.Sequential(
        nn.Conv2d(cin, cmid, 3, padding=1, bias=False), nn.BatchNorm2d(cmid, momentum=momentum), nn.ReLU(inplace=True),
        nn.Conv2d(cmid, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout, momentum=momentum), nn.ReLU(inplace=True))


class UNet(nn.Module):
    """train/src/nets/unet.rs: max-pool downs, bilinear (aligned corners) ups, skip first; `c` the config's
    model table (encoder_widths, decoder_widths, batch_norm_momentum); the head's logits, no activation."""

    def __init__(self, c, cin, cout):
        super().__init__()
        enc, dec, mom = c["encoder_widths"], c["decoder_widths"], c.get("batch_norm_momentum", 0.1)
        self.inc = double_conv(cin, enc[0], enc[0], mom)
        self.downs = nn.ModuleList(double_conv(enc[k - 1], enc[k], enc[k], mom) for k in range(1, len(enc)))
        ups, prev, levels = [], enc[len(dec)], len(dec)
        for k in range(levels):
            ci = prev + enc[levels - 1 - k]
            ups.append(double_conv(ci, ci // 2, dec[k], mom))
            prev = dec[k]
        self.ups = nn.ModuleList(ups)
        self.head = nn.Conv2d(dec[-1], cout, 1)

    def forward(self, x):
        skips = [self.inc(x)]
        for d in self.downs:
            skips.append(d(F.max_pool2d(skips[-1], 2)))
        x = skips.pop()
        for u in self.ups:
            x = F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=True)
            x = u(torch.cat([skips.pop(), x], 1))
        return self.head(x)


# The SR-Net widths at the paper's sizes (configs/sr-paper.toml).
SR_PAPER = {"encoder_widths": [64, 128, 256, 512, 512], "decoder_widths": [256, 128, 64, 64]}


def vgg16_features():
    """VGG16's convolutions up to relu4_3 (random weights), frozen."""
    cfg = [(3, 64), (64, 64), "M", (64, 128), (128, 128), "M", (128, 256), (256, 256), (256, 256), "M",
           (256, 512), (512, 512), (512, 512)]
    layers = []
    for c in cfg:
        layers += [nn.MaxPool2d(2)] if c == "M" else [nn.Conv2d(c[0], c[1], 3, padding=1), nn.ReLU()]
    m = nn.Sequential(*layers)
    for p in m.parameters():
        p.requires_grad_(False)
    return m


VGG_MEAN = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
VGG_STD = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
VGG_TAPS = {3, 8, 15, 22}  # after relu1_2, relu2_2, relu3_3, relu4_3


def vgg_features(vgg, x):
    """The perceptual loss's features of a one-channel image: repeated to RGB, ImageNet-normalised, the taps."""
    x = (x.repeat(1, 3, 1, 1) - VGG_MEAN) / VGG_STD
    out = []
    for i, layer in enumerate(vgg):
        x = layer(x)
        if i in VGG_TAPS:
            out.append(x)
    return out
