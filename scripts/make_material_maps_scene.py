#!/usr/bin/env python3
"""Writes the images of tests/data/material_maps/ (run from the repository
root; the scene file itself, scene.toml, is hand-written):

    python3 scripts/make_material_maps_scene.py

- checker.png: an 8 x 8 sRGB checker, the floor's `texture`;
- rough.png: 32 x 32 linear roughness rising from 0 (left) to 1 (right),
  the panel's `roughness_texture`;
- metal.png: 32 x 32 horizontal bands of metallic 1 and 0 (the top band
  metal), the panel's `metallic_texture`;
- quadrants.png: 8 x 8 sRGB quadrants (red top left, green top right,
  blue bottom left, white bottom right), the lamp's `emission_texture`.

Standard library only (the PNG writer of make_pbr_test_models.py).
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_pbr_test_models import png  # noqa: E402

OUT = "tests/data/material_maps"


def grey(v):
    return (v, v, v)


def main():
    images = {
        "checker.png": png(8, 8, lambda x, y: grey(230) if (x + y) % 2 == 0 else grey(60)),
        "rough.png": png(32, 32, lambda x, y: grey(round(255 * x / 31))),
        "metal.png": png(32, 32, lambda x, y: grey(255 if (y // 8) % 2 == 0 else 0)),
        "quadrants.png": png(8, 8, lambda x, y: [[(230, 40, 30), (40, 200, 40)],
                                                 [(40, 60, 230), (240, 240, 240)]][y // 4][x // 4]),
    }
    for name, data in images.items():
        with open(os.path.join(OUT, name), "wb") as f:
            f.write(data)


if __name__ == "__main__":
    main()
