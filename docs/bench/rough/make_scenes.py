#!/usr/bin/env python3
"""Write the rough-material scenes of docs/bench/rough/ from scenes/cornell_path.toml.

    python3 docs/bench/rough/make_scenes.py

mitsuba_r{010,030,060}.toml: the path-traced Cornell box with its white
sphere a rough white-ish mirror (reflectance 0.9, Mitsuba's roughconductor)
and its glass sphere rough glass (IOR 1.5, Mitsuba's roughdielectric), at
128x128 (for scripts/mitsuba_compare.py). sweep_r{000,010,030,060,100}.toml:
the same box with a rough gold metal sphere (Schlick Fresnel) and a rough
glass sphere, for the roughness sweep images.
"""
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
BASE = open(os.path.join(ROOT, "scenes", "cornell_path.toml")).read()


def body():
    # Everything from the camera on (the file's own header comment dropped);
    # 128x128 pixels.
    s = BASE[BASE.index("[camera]"):]
    s = re.sub(r"width = \d+", "width = 128", s)
    s = re.sub(r"height = \d+", "height = 128", s)
    return s


def write(name, header, materials, left, right):
    s = body()
    s = s.replace("[[lights]]", materials + "\n[[lights]]", 1)
    # The spheres are the last two objects: white (left), glass (right).
    objs = s.split("[[objects]]")
    assert 'type = "sphere"' in objs[-2] and 'material = "white"' in objs[-2]
    objs[-2] = objs[-2].replace('material = "white"', f'material = "{left}"')
    assert 'material = "glass"' in objs[-1]
    objs[-1] = objs[-1].replace('material = "glass"', f'material = "{right}"')
    s = "[[objects]]".join(objs)
    with open(os.path.join(HERE, name), "w") as f:
        f.write(f"# {name} — written by docs/bench/rough/make_scenes.py; {header}\n\n" + s)


for r in (0.1, 0.3, 0.6):
    write(f"mitsuba_r{round(r * 100):03d}.toml",
          f"Cornell box with a rough mirror and rough glass, roughness {r}",
          f"[materials.rough_mirror]\ntype = \"mirror\"\nreflectance = [0.9, 0.9, 0.9]\nroughness = {r}\n\n"
          f"[materials.rough_glass]\ntype = \"glass\"\nior = 1.5\nroughness = {r}\n",
          "rough_mirror", "rough_glass")
for r in (0.0, 0.1, 0.3, 0.6, 1.0):
    write(f"sweep_r{round(r * 100):03d}.toml",
          f"Cornell box with rough gold and rough glass, roughness {r}",
          f"[materials.gold]\ntype = \"metal\"\nreflectance = [1.0, 0.78, 0.34]\nroughness = {r}\n\n"
          f"[materials.rough_glass]\ntype = \"glass\"\nior = 1.5\nroughness = {r}\n",
          "gold", "rough_glass")
