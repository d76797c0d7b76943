#!/usr/bin/env python3
"""Composes docs/pbr/contact_sheet.png from the sample-model renders in
docs/pbr/ (run from the repository root after rendering them with the
commands in docs/pbr/README.md; needs Pillow: `pip install pillow`):

    python3 scripts/make_contact_sheet.py

Each render is scaled to fit a 320 x 240 tile (aspect kept) and labelled
with its file name and what it shows. A missing render is an error: the
sheet shows every model or is not written.
"""
import os
import sys

from PIL import Image, ImageDraw

DOCS = "docs/pbr"
TILES = [
    ("pbr_spheres.png", "metallic x roughness grid"),
    ("pbr_textured.png", "metal-rough + emissive maps, transform"),
    ("material_maps.png", "TOML texture keys"),
    ("normal_mapped.png", "normalTexture"),
    ("alpha_masked.png", "alphaMode MASK / BLEND"),
    ("transmission.png", "KHR_materials_transmission"),
]
W, H, LABEL, COLS = 320, 240, 18, 3


def main():
    missing = [n for n, _ in TILES if not os.path.isfile(os.path.join(DOCS, n))]
    if missing:
        sys.exit("missing renders: " + ", ".join(missing))
    rows = (len(TILES) + COLS - 1) // COLS
    sheet = Image.new("RGB", (COLS * W, rows * (H + LABEL)), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for i, (name, what) in enumerate(TILES):
        img = Image.open(os.path.join(DOCS, name)).convert("RGB")
        img.thumbnail((W, H))
        x, y = (i % COLS) * W, (i // COLS) * (H + LABEL)
        sheet.paste(img, (x + (W - img.width) // 2, y + (H - img.height) // 2))
        draw.text((x + 4, y + H + 3), "%s: %s" % (name, what), fill=(220, 220, 220))
    sheet.save(os.path.join(DOCS, "contact_sheet.png"))


if __name__ == "__main__":
    main()
