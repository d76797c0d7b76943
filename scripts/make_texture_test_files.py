#!/usr/bin/env python3
"""Writes the textured test files (run from the repository root):

    python3 scripts/make_texture_test_files.py

tests/data/textured/:
- quadrants.png: 16x16 sRGB, four flat quadrants (top-left red, top-right
  green, bottom-left blue, bottom-right light grey), so a flipped or
  mirrored lookup shows in which colour lands where;
- checker.png: 8x8, 2x2-texel cells of two greys;
- quad.obj + quad.mtl: the square [-1, 1]^2 in z = 0 facing +z, `vt` with
  v up (OBJ's convention), material `photo` = Kd 1 1 1 + map_Kd
  quadrants.png; a second square `tiles` behind it with coordinates from
  -1.5 to 2.5 (repeat) on checker.png;
- textured.gltf (images as files) and textured.glb (images in buffer
  views): a node hierarchy with a floor tiled 4x by checker.png (REPEAT),
  a cube with quadrants.png (CLAMP_TO_EDGE in s, MIRRORED_REPEAT in t), a
  glossy cube with quadrants.png on TEXCOORD_1 (REPEAT), an untextured red
  cube, a camera and a point light;

tests/bad_input/: hostile textured glTF files (tests/bad_input.rs lists
what each must give): texture coordinates of the wrong type or not finite
(errors), an image URL (a warning, the base colour used).

Standard library only (PNG written with zlib).
"""
import base64
import copy
import json
import math
import os
import struct
import zlib

DIR = "tests/data/textured"

RED, GREEN, BLUE, GREY = (200, 30, 30), (30, 200, 30), (30, 30, 200), (230, 230, 230)


def png(w, h, pixel):
    """An 8-bit RGB PNG of w x h whose pixel (x, y) (y = 0 the top row) is pixel(x, y)."""
    raw = b"".join(b"\0" + bytes(c for x in range(w) for c in pixel(x, y)) for y in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def quadrants():
    return png(16, 16, lambda x, y: (RED if x < 8 else GREEN) if y < 8 else (BLUE if x < 8 else GREY))


def checker():
    return png(8, 8, lambda x, y: (200, 200, 200) if (x // 2 + y // 2) % 2 == 0 else (40, 40, 40))


QUAD_OBJ = """# kdray texture test: scripts/make_texture_test_files.py
mtllib quad.mtl
v -1 -1 0
v 1 -1 0
v 1 1 0
v -1 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
usemtl photo
f 1/1/1 2/2/1 3/3/1 4/4/1
v -3 -3 -1
v 3 -3 -1
v 3 3 -1
v -3 3 -1
vt -1.5 -1.5
vt 2.5 -1.5
vt 2.5 2.5
vt -1.5 2.5
usemtl tiles
f 5/5/1 6/6/1 7/7/1 8/8/1
"""

QUAD_MTL = """# kdray texture test: scripts/make_texture_test_files.py
newmtl photo
Kd 1 1 1
map_Kd quadrants.png
newmtl tiles
Kd 0.9 0.8 0.7
Ks 0.2 0.2 0.2
Ns 20
map_Kd checker.png
"""


def cube():
    """24 vertices (4 per face), flat normals, per-face uvs (0,0) (1,0) (1,1)
    (0,1) in image convention, 36 u16 indices, the cube [-0.5, 0.5]^3."""
    pos, nrm, uv, idx = [], [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = [0.0, 0.0, 0.0]
            n[axis] = sign
            u = [0.0, 0.0, 0.0]
            v = [0.0, 0.0, 0.0]
            u[(axis + 1) % 3] = 0.5
            v[(axis + 2) % 3] = 0.5
            c = [0.5 * x for x in n]
            base = len(pos)
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pos.append([c[i] + su * u[i] + sv * v[i] for i in range(3)])
                uv.append([(su + 1) / 2, (1 - sv) / 2])
            nrm += [n] * 4
            tri = [0, 1, 2, 0, 2, 3] if sign > 0 else [0, 2, 1, 0, 3, 2]
            idx += [base + t for t in tri]
    return pos, nrm, uv, idx


def pack(fmt, rows):
    data = b"".join(struct.pack(fmt, *r) for r in rows)
    return data + b"\0" * (-len(data) % 4)


def quat(axis, deg):
    a = math.radians(deg) / 2
    q = [0.0, 0.0, 0.0, math.cos(a)]
    q[axis] = math.sin(a)
    return q


def scene(embed_images):
    pos, nrm, uv, idx = cube()
    floor_pos = [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]]
    floor_uv = [[0, 0], [4, 0], [4, 4], [0, 4]]
    floor_idx = [0, 2, 1, 0, 3, 2]
    shifted_uv = [[a + 0.25, b - 0.5] for a, b in uv]
    chunks = [pack("<3f", pos), pack("<3f", nrm), pack("<2f", uv), pack("<H", [[i] for i in idx]),
              pack("<3f", floor_pos), pack("<2f", floor_uv), pack("<H", [[i] for i in floor_idx]),
              pack("<2f", shifted_uv)]
    images = [quadrants(), checker()]
    if embed_images:
        chunks += [i + b"\0" * (-len(i) % 4) for i in images]
    views, offset = [], 0
    for c in chunks:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(c)})
        offset += len(c)
    if embed_images:
        for k, i in enumerate(images):
            views[8 + k]["byteLength"] = len(i)
    blob = b"".join(chunks)

    def acc(view, count, typ, comp=5126, **kw):
        a = {"bufferView": view, "componentType": comp, "count": count, "type": typ}
        a.update(kw)
        return a

    accessors = [
        acc(0, 24, "VEC3", min=[-0.5] * 3, max=[0.5] * 3),
        acc(1, 24, "VEC3"),
        acc(2, 24, "VEC2"),
        acc(3, 36, "SCALAR", comp=5123),
        acc(4, 4, "VEC3", min=[-1, 0, -1], max=[1, 0, 1]),
        acc(5, 4, "VEC2"),
        acc(6, 6, "SCALAR", comp=5123),
        acc(7, 24, "VEC2"),
    ]
    if embed_images:
        image_list = [{"bufferView": 8, "mimeType": "image/png"}, {"bufferView": 9, "mimeType": "image/png"}]
    else:
        image_list = [{"uri": "quadrants.png"}, {"uri": "checker.png"}]
    cube_prim = lambda m: {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "TEXCOORD_1": 7},
                           "indices": 3, "material": m}
    return blob, {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_texture_test_files.py"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": accessors,
        "images": image_list,
        "samplers": [{"wrapS": 10497, "wrapT": 10497}, {"wrapS": 33071, "wrapT": 33648}],
        "textures": [{"source": 1, "sampler": 0}, {"source": 0, "sampler": 1}, {"source": 0}],
        "materials": [
            {"name": "tiles", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0,
                                                       "roughnessFactor": 1, "baseColorTexture": {"index": 0}}},
            {"name": "photo", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0,
                                                       "roughnessFactor": 1, "baseColorTexture": {"index": 1}}},
            {"name": "glossy photo", "pbrMetallicRoughness": {
                "baseColorFactor": [0.9, 0.9, 1, 1], "metallicFactor": 0, "roughnessFactor": 0.5,
                "baseColorTexture": {"index": 2, "texCoord": 1}}},
            {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.1, 0.1, 1], "metallicFactor": 0,
                                                     "roughnessFactor": 1}},
        ],
        "meshes": [
            {"name": "floor", "primitives": [{"attributes": {"POSITION": 4, "TEXCOORD_0": 5}, "indices": 6,
                                              "material": 0}]},
            {"name": "photo cube", "primitives": [cube_prim(1)]},
            {"name": "glossy cube", "primitives": [cube_prim(2)]},
            {"name": "red cube", "primitives": [cube_prim(3)]},
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.75, "znear": 0.1, "aspectRatio": 1.333}}],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 1, 1],
                                                            "intensity": 683 * 6}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 5, 6]}],
        "nodes": [
            {"name": "floor", "mesh": 0, "scale": [3, 1, 3], "children": [1]},
            {"name": "cubes", "translation": [0, 0.5, 0], "scale": [1 / 3, 1, 1 / 3], "children": [2, 3, 4]},
            {"name": "photo cube", "mesh": 1, "translation": [-1.2, 0, 0], "rotation": quat(1, 30)},
            {"name": "glossy cube", "mesh": 2, "translation": [1.2, 0, 0], "rotation": quat(1, -30)},
            {"name": "red cube", "mesh": 3, "translation": [0, 0, -1.5]},
            {"name": "camera", "camera": 0, "translation": [0, 1.8, 4.5], "rotation": quat(0, -18)},
            {"name": "key light", "translation": [1.5, 3, 2.5], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        ],
    }


def glb(doc, blob):
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    blob += b"\0" * (-len(blob) % 4)
    total = 12 + 8 + len(j) + 8 + len(blob)
    return (b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(j)) + b"JSON" + j
            + struct.pack("<I", len(blob)) + b"BIN\0" + blob)


def write(name, data, mode="wb"):
    with open(os.path.join(DIR, name), mode) as f:
        f.write(data)


def bad_cases():
    """(path, document) of each hostile case, from the .gltf sample."""
    out = []

    def case(path, edit):
        blob, doc = scene(embed_images=False)
        blob = edit(doc, blob) or blob
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        doc["buffers"][0]["byteLength"] = len(blob)
        out.append((path, doc))

    def vec3(doc, blob):
        doc["accessors"][2]["type"] = "VEC3"
        doc["accessors"][2]["count"] = 16

    def nan(doc, blob):
        view = doc["bufferViews"][2]
        b = bytearray(blob)
        b[view["byteOffset"] + 12:view["byteOffset"] + 16] = struct.pack("<f", float("nan"))
        return bytes(b)

    def url(doc, blob):
        doc["images"][0]["uri"] = "https://example.com/quadrants.png"

    case("tests/bad_input/gltf_texcoord_vec3.gltf", vec3)
    case("tests/bad_input/gltf_texcoord_nan.gltf", nan)
    case("tests/bad_input/warn/gltf_image_url.gltf", url)
    return out


def main():
    os.makedirs(DIR, exist_ok=True)
    write("quadrants.png", quadrants())
    write("checker.png", checker())
    write("quad.obj", QUAD_OBJ, "w")
    write("quad.mtl", QUAD_MTL, "w")
    blob, doc = scene(embed_images=False)
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    write("textured.gltf", json.dumps(doc, indent=1) + "\n", "w")
    blob, doc = scene(embed_images=True)
    write("textured.glb", glb(doc, blob))
    for path, doc in bad_cases():
        with open(path, "w") as f:
            f.write(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
