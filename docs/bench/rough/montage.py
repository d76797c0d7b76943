#!/usr/bin/env python3
"""montage.py OUT.png A.exr B.exr ...: the linear EXRs side by side, sRGB-encoded
after clamping to [0, 1] (kdray's `standard` PNG encoding), one 4-pixel gap."""
import sys

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
imgs = [np.array(mi.Bitmap(p), dtype=np.float32)[:, :, :3] for p in sys.argv[2:]]
h = max(i.shape[0] for i in imgs)
gap = np.ones((h, 4, 3), dtype=np.float32)
row = []
for i in imgs:
    row += [i, gap]
strip = np.concatenate(row[:-1], axis=1).clip(0, 1)
srgb = np.where(strip <= 0.0031308, 12.92 * strip, 1.055 * np.power(strip, 1 / 2.4) - 0.055)
mi.Bitmap((srgb * 255 + 0.5).astype(np.uint8)).write(sys.argv[1])
