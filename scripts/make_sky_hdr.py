#!/usr/bin/env python3
"""Writes scenes/sky.hdr: a 256 x 128 equirectangular Radiance HDR sky for
kdray's environment-map scenes (kdray's mapping: +Y the top row, -Z the
image centre): a blue gradient, brighter and whiter at the horizon, a dim
brown ground, and a small sun (radius 2 degrees, radiance 750), 35 degrees
above the horizon. Run from the repository root; no dependencies."""
import math

W, H = 256, 128
SUN_DIR = (math.cos(math.radians(35)) * math.sin(math.radians(40)),
           math.sin(math.radians(35)),
           -math.cos(math.radians(35)) * math.cos(math.radians(40)))
SUN_COS = math.cos(math.radians(2.0))  # 2 degree radius


def radiance(x, y):
    u, v = (x + 0.5) / W, (y + 0.5) / H
    theta, phi = v * math.pi, (u - 0.5) * 2 * math.pi
    d = (math.sin(theta) * math.sin(phi), math.cos(theta), -math.sin(theta) * math.cos(phi))
    if d[1] < 0:
        return (0.08, 0.06, 0.04)
    t = d[1]
    sky = tuple(a * (1 - t) + b * t for a, b in zip((0.9, 0.95, 1.0), (0.25, 0.45, 0.9)))
    if sum(p * q for p, q in zip(d, SUN_DIR)) > SUN_COS:
        return tuple(c * 750.0 for c in (1.0, 0.95, 0.85))
    return sky


def rgbe(r, g, b):
    m = max(r, g, b)
    if m < 1e-32:
        return bytes(4)
    mant, e = math.frexp(m)
    s = mant * 256.0 / m
    return bytes((int(r * s), int(g * s), int(b * s), e + 128))


with open("scenes/sky.hdr", "wb") as f:
    f.write(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n")
    f.write(f"-Y {H} +X {W}\n".encode())
    for y in range(H):
        f.write(b"".join(rgbe(*radiance(x, y)) for x in range(W)))
