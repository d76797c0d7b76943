#!/usr/bin/env python3
"""Writes the glTF test models of issue 31 (run from the repository root):

    python3 scripts/make_pbr_test_models.py

- tests/data/gltf/pbr_spheres.gltf: a 5 x 5 grid of UV spheres over
  metallic (rows, 0 at the bottom to 1 at the top) x roughness (columns,
  0 on the left to 1 on the right), base colour (0.9, 0.55, 0.25), like
  Khronos' MetalRoughSpheres (which cannot be fetched here), with a
  camera and a point light, on a grey floor.
- tests/data/gltf/pbr_textured.gltf: the textures of issue 31, step 1 (a
  few kB): two spheres with an 8 x 8 metallicRoughnessTexture (linear; B =
  metallic rising with u, G = roughness rising with v) under
  KHR_texture_transform (scale, rotation), the second also with a
  base-colour checker (offset, scale), and an emissive panel (an 8 x 8 sRGB
  emissiveTexture of warm and cool stripes and black cells, rotated,
  scaled and offset; emissiveFactor 1 x KHR_materials_emissive_strength 3)
  lighting them and a grey floor, with a dim point light.
- tests/data/gltf/transmission_sphere.gltf: KHR_materials_transmission
  (thin-walled amber and frosted spheres, a KHR_materials_volume glass
  ball) before a checker wall under an emissive panel (`transmission`).
- tests/data/gltf/alpha_masked.gltf: alpha (issue 31): a fence panel,
  alphaMode MASK (alphaCutoff 0.5), whose 16 x 16 RGBA base-colour
  texture has 2 x 2-texel holes (alpha 0) on a 4-texel grid, repeated
  twice across the panel, and a pane of alphaMode BLEND with
  baseColorFactor alpha 0.35, in front of an orange sphere on a grey
  floor, lit by a point light above and behind the fence that casts its
  holes onto the floor in front of it; its texture alone as
  tests/data/textured/alpha_holes.png (a fuzz seed).
- tests/data/gltf/normal_mapped.gltf: normal maps (issue 31): a panel
  facing the camera with a 32 x 32 brick normal map (bevelled brick
  edges; linear RGB = 0.5 + 0.5 n, x along u, y up the image) and its
  TANGENT (1, 0, 0, 1), and a sphere with the same map (scale 1.5,
  KHR_texture_transform scale 3 x 2) and no TANGENT (MikkTSpace's), under
  a raking point light.

Buffers and images are embedded as base64 data URIs (self-contained
text). Standard library only (PNG written with zlib).
"""
import base64
import json
import math
import struct
import zlib

STEPS = 5


def png(w, h, pixel, colour_type=2):
    """An 8-bit PNG of w x h whose pixel (x, y) (y = 0 the top row) is
    pixel(x, y): RGB (colour type 2) or RGBA (6)."""
    raw = b"".join(b"\0" + bytes(c for x in range(w) for c in pixel(x, y)) for y in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def data_uri(mime, data):
    return "data:%s;base64,%s" % (mime, base64.b64encode(data).decode())


def write_gltf(path, doc):
    """Writes the glTF document doc as indented JSON (one trailing newline)."""
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def uv_sphere(rings=12, segments=24, uvs=None):
    """Positions (= normals) and u16 indices of the unit sphere, wound
    counter-clockwise seen from outside; texture coordinates (u = j /
    segments, v = i / rings from the top) appended to `uvs` if given."""
    pos, idx = [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segments + 1):
            ph = 2 * math.pi * j / segments
            pos.append([math.sin(th) * math.cos(ph), math.cos(th), -math.sin(th) * math.sin(ph)])
            if uvs is not None:
                uvs.append([j / segments, i / rings])
    for i in range(rings):
        for j in range(segments):
            a = i * (segments + 1) + j
            b = a + segments + 1
            # The rows at the poles are one point each: one triangle per
            # quad there (no zero-area triangles).
            if i != 0:
                idx += [a, b, a + 1]
            if i != rings - 1:
                idx += [a + 1, b, b + 1]
    return pos, idx


class Buffer:
    """One glTF buffer being written: its bytes, buffer views and accessors
    (each view 4-byte aligned)."""

    def __init__(self):
        self.blob = b""
        self.views, self.accessors = [], []

    def add(self, data, count, kind, ctype, target, minmax=None):
        """Appends `data` as a view and an accessor; returns the accessor."""
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data), "target": target})
        self.blob += data + b"\0" * (-len(data) % 4)
        a = {"bufferView": len(self.views) - 1, "componentType": ctype, "count": count, "type": kind}
        if minmax:
            a["min"], a["max"] = minmax
        self.accessors.append(a)
        return len(self.accessors) - 1


def vec3(vs):
    return b"".join(struct.pack("<3f", *v) for v in vs)


def vec2(vs):
    return b"".join(struct.pack("<2f", *v) for v in vs)


def u16(vs):
    return struct.pack("<%dH" % len(vs), *vs)


def spheres():
    pos, idx = uv_sphere()
    floor = [[-4, 0, -3], [4, 0, -3], [4, 0, 3], [-4, 0, 3]]
    floor_idx = [0, 2, 1, 0, 3, 2]
    buf = Buffer()
    add = buf.add

    p = add(vec3(pos), len(pos), "VEC3", 5126, 34962, ([-1, -1, -1], [1, 1, 1]))
    n = add(vec3(pos), len(pos), "VEC3", 5126, 34962)
    i = add(u16(idx), len(idx), "SCALAR", 5123, 34963)
    fp = add(vec3(floor), 4, "VEC3", 5126, 34962, ([-4, 0, -3], [4, 0, 3]))
    fi = add(u16(floor_idx), 6, "SCALAR", 5123, 34963)
    materials, meshes, nodes = [], [], []
    for row in range(STEPS):
        for col in range(STEPS):
            metallic, roughness = row / (STEPS - 1), col / (STEPS - 1)
            materials.append({
                "name": f"metallic {metallic:g} roughness {roughness:g}",
                "pbrMetallicRoughness": {
                    "baseColorFactor": [0.9, 0.55, 0.25, 1],
                    "metallicFactor": metallic,
                    "roughnessFactor": roughness,
                },
            })
            meshes.append({"primitives": [{"attributes": {"POSITION": p, "NORMAL": n}, "indices": i,
                                           "material": len(materials) - 1}]})
            nodes.append({"mesh": len(meshes) - 1, "scale": [0.4] * 3,
                          "translation": [(col - 2) * 1.0, 0.45 + row * 1.0, 0]})
    materials.append({"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1],
                                                                 "metallicFactor": 0, "roughnessFactor": 1}})
    meshes.append({"primitives": [{"attributes": {"POSITION": fp}, "indices": fi, "material": len(materials) - 1}]})
    nodes.append({"mesh": len(meshes) - 1})
    nodes.append({"camera": 0, "translation": [0, 2.45, 7.5]})
    nodes.append({"translation": [2, 6, 6], "extensions": {"KHR_lights_punctual": {"light": 0}}})
    doc = {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_pbr_test_models.py"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 40000}]}},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.75, "znear": 0.1, "aspectRatio": 1.0}}],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(buf.blob).decode()}],
    }
    write_gltf("tests/data/gltf/pbr_spheres.gltf", doc)


def metal_rough_png():
    # Linear data: G = roughness (rows, 0.1 at the top to 0.9), B = metallic
    # (columns, 0 to 1); R unused (occlusion in packed ORM textures).
    return png(8, 8, lambda x, y: (255, round(255 * (0.1 + 0.8 * y / 7)), round(255 * x / 7)))


def emissive_png():
    warm, cool, black = (255, 170, 60), (60, 140, 255), (0, 0, 0)
    return png(8, 8, lambda x, y: black if (x // 2 + y // 2) % 3 == 2 else (warm if x < 4 else cool))


def checker_png():
    return png(4, 4, lambda x, y: (230, 230, 230) if (x + y) % 2 == 0 else (90, 90, 90))


def textured():
    uvs = []
    pos, idx = uv_sphere(uvs=uvs)
    # The panel: x in [-1.2, 1.2], y in [0.3, 1.9], z = -1.2, facing +z;
    # uv (0, 0) at its top-left corner.
    panel = [[-1.2, 1.9, -1.2], [-1.2, 0.3, -1.2], [1.2, 0.3, -1.2], [1.2, 1.9, -1.2]]
    panel_uv = [[0, 0], [0, 1], [1, 1], [1, 0]]
    panel_idx = [0, 1, 2, 0, 2, 3]
    floor = [[-3, 0, -2], [3, 0, -2], [3, 0, 3], [-3, 0, 3]]
    floor_idx = [0, 2, 1, 0, 3, 2]
    buf = Buffer()
    add = buf.add

    sp = add(vec3(pos), len(pos), "VEC3", 5126, 34962, ([-1, -1, -1], [1, 1, 1]))
    sn = add(vec3(pos), len(pos), "VEC3", 5126, 34962)
    st = add(vec2(uvs), len(uvs), "VEC2", 5126, 34962)
    si = add(u16(idx), len(idx), "SCALAR", 5123, 34963)
    pp = add(vec3(panel), 4, "VEC3", 5126, 34962, ([-1.2, 0.3, -1.2], [1.2, 1.9, -1.2]))
    pt = add(vec2(panel_uv), 4, "VEC2", 5126, 34962)
    pi = add(u16(panel_idx), 6, "SCALAR", 5123, 34963)
    fp = add(vec3(floor), 4, "VEC3", 5126, 34962, ([-3, 0, -2], [3, 0, 3]))
    fi = add(u16(floor_idx), 6, "SCALAR", 5123, 34963)
    xf = lambda **kw: {"extensions": {"KHR_texture_transform": kw}}
    materials = [
        {"name": "metal-rough sphere",
         "pbrMetallicRoughness": {
             "baseColorFactor": [0.9, 0.6, 0.3, 1], "metallicFactor": 1, "roughnessFactor": 1,
             "metallicRoughnessTexture": {"index": 0, **xf(scale=[2, 1])}}},
        {"name": "checker metal-rough sphere",
         "pbrMetallicRoughness": {
             "baseColorFactor": [0.8, 0.8, 1, 1], "metallicFactor": 0.8, "roughnessFactor": 0.9,
             "baseColorTexture": {"index": 2, **xf(offset=[0.125, 0], scale=[6, 3])},
             "metallicRoughnessTexture": {"index": 0, **xf(rotation=1.0, scale=[1, 2])}}},
        {"name": "emissive panel",
         "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.1, 0.1, 1], "metallicFactor": 0, "roughnessFactor": 1},
         "emissiveFactor": [1, 1, 1],
         "emissiveTexture": {"index": 1, **xf(offset=[0.3, 0.1], rotation=0.4, scale=[1.5, 1.25])},
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 3}}},
        {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1],
                                                   "metallicFactor": 0, "roughnessFactor": 1}},
    ]
    sphere_attrs = {"POSITION": sp, "NORMAL": sn, "TEXCOORD_0": st}
    meshes = [
        {"primitives": [{"attributes": sphere_attrs, "indices": si, "material": 0}]},
        {"primitives": [{"attributes": sphere_attrs, "indices": si, "material": 1}]},
        {"primitives": [{"attributes": {"POSITION": pp, "TEXCOORD_0": pt}, "indices": pi, "material": 2}]},
        {"primitives": [{"attributes": {"POSITION": fp}, "indices": fi, "material": 3}]},
    ]
    nodes = [
        {"mesh": 0, "scale": [0.5] * 3, "translation": [-0.65, 0.5, 0.2]},
        {"mesh": 1, "scale": [0.5] * 3, "translation": [0.65, 0.5, 0.2]},
        {"mesh": 2},
        {"mesh": 3},
        {"camera": 0, "translation": [0, 1.1, 4.2]},
        {"translation": [1.5, 3, 3], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    ]
    doc = {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_pbr_test_models.py"},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_texture_transform", "KHR_materials_emissive_strength"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 1500}]}},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "samplers": [{"wrapS": 10497, "wrapT": 10497}],
        "images": [{"uri": data_uri("image/png", metal_rough_png())},
                   {"uri": data_uri("image/png", emissive_png())},
                   {"uri": data_uri("image/png", checker_png())}],
        "textures": [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}, {"source": 2, "sampler": 0}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 1.0}}],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.blob), "uri": data_uri("application/octet-stream", buf.blob)}],
    }
    write_gltf("tests/data/gltf/pbr_textured.gltf", doc)


def sharp_checker_png():
    # 32 x 32 texels in 4 x 4 cells: sharp under bilinear filtering.
    return png(32, 32, lambda x, y: (230, 230, 230) if (x // 4 + y // 4) % 2 == 0 else (40, 40, 40))


def transmission():
    """tests/data/gltf/transmission_sphere.gltf: KHR_materials_transmission
    (with KHR_materials_ior) before a checker wall lit by an emissive
    panel: a thin-walled amber sphere (transmission 1, roughness 0; no
    KHR_materials_volume: light goes through undeviated), a thin-walled
    frosted tinted one (transmission 1, roughness 0.35), and a glass ball
    (KHR_materials_volume thickness 1, ior 1.5, roughness 0.02: refracts,
    so the checker shows upside down through it)."""
    pos, idx = uv_sphere()
    wall = [[-2.4, 2.4, -1.0], [-2.4, 0, -1.0], [2.4, 0, -1.0], [2.4, 2.4, -1.0]]
    wall_uv = [[0, 0], [0, 1], [1, 1], [1, 0]]
    quad_idx = [0, 1, 2, 0, 2, 3]
    floor = [[-3, 0, -1.0], [3, 0, -1.0], [3, 0, 3], [-3, 0, 3]]
    floor_idx = [0, 2, 1, 0, 3, 2]
    # The lamp: a panel above and in front, facing down.
    lamp = [[-1.5, 3.0, 0.5], [1.5, 3.0, 0.5], [1.5, 3.0, 2.5], [-1.5, 3.0, 2.5]]
    lamp_idx = [0, 1, 2, 0, 2, 3]
    buf = Buffer()
    add = buf.add
    sp = add(vec3(pos), len(pos), "VEC3", 5126, 34962, ([-1, -1, -1], [1, 1, 1]))
    sn = add(vec3(pos), len(pos), "VEC3", 5126, 34962)
    si = add(u16(idx), len(idx), "SCALAR", 5123, 34963)
    wp = add(vec3(wall), 4, "VEC3", 5126, 34962, ([-2.4, 0, -1.0], [2.4, 2.4, -1.0]))
    wt = add(vec2(wall_uv), 4, "VEC2", 5126, 34962)
    wi = add(u16(quad_idx), 6, "SCALAR", 5123, 34963)
    fp = add(vec3(floor), 4, "VEC3", 5126, 34962, ([-3, 0, -1.0], [3, 0, 3]))
    fi = add(u16(floor_idx), 6, "SCALAR", 5123, 34963)
    lp = add(vec3(lamp), 4, "VEC3", 5126, 34962, ([-1.5, 3.0, 0.5], [1.5, 3.0, 2.5]))
    li = add(u16(lamp_idx), 6, "SCALAR", 5123, 34963)
    tr = lambda t, **ext: {"KHR_materials_transmission": {"transmissionFactor": t}, **ext}
    materials = [
        {"name": "thin amber", "pbrMetallicRoughness": {
            "baseColorFactor": [1, 0.75, 0.45, 1], "metallicFactor": 0, "roughnessFactor": 0},
         "extensions": tr(1.0)},
        {"name": "thin frosted tinted", "pbrMetallicRoughness": {
            "baseColorFactor": [0.5, 0.8, 1.0, 1], "metallicFactor": 0, "roughnessFactor": 0.35},
         "extensions": tr(1.0)},
        {"name": "glass ball (volume)", "pbrMetallicRoughness": {
            "baseColorFactor": [1, 0.9, 0.7, 1], "metallicFactor": 0, "roughnessFactor": 0.02},
         "extensions": tr(1.0, KHR_materials_ior={"ior": 1.5},
                          KHR_materials_volume={"thicknessFactor": 1.0})},
        {"name": "checker wall", "pbrMetallicRoughness": {
            "baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0, "roughnessFactor": 1,
            "baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {"scale": [1, 0.5]}}}}},
        {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1],
                                                   "metallicFactor": 0, "roughnessFactor": 1}},
        {"name": "lamp", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0,
                                                  "roughnessFactor": 1},
         "emissiveFactor": [1, 1, 1], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}},
    ]
    sphere = {"POSITION": sp, "NORMAL": sn}
    meshes = [{"primitives": [{"attributes": sphere, "indices": si, "material": m}]} for m in range(3)] + [
        {"primitives": [{"attributes": {"POSITION": wp, "TEXCOORD_0": wt}, "indices": wi, "material": 3}]},
        {"primitives": [{"attributes": {"POSITION": fp}, "indices": fi, "material": 4}]},
        {"primitives": [{"attributes": {"POSITION": lp}, "indices": li, "material": 5}]},
    ]
    nodes = [
        {"mesh": 0, "scale": [0.55] * 3, "translation": [-1.3, 0.6, 0.4]},
        {"mesh": 1, "scale": [0.55] * 3, "translation": [0, 0.6, 0.4]},
        {"mesh": 2, "scale": [0.55] * 3, "translation": [1.3, 0.6, 0.4]},
        {"mesh": 3},
        {"mesh": 4},
        {"mesh": 5},
        {"camera": 0, "translation": [0, 0.8, 4.6]},
    ]
    doc = {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_pbr_test_models.py"},
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume",
                           "KHR_texture_transform", "KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "samplers": [{"wrapS": 10497, "wrapT": 10497}],
        "images": [{"uri": data_uri("image/png", sharp_checker_png())}],
        "textures": [{"source": 0, "sampler": 0}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.55, "znear": 0.1, "aspectRatio": 1.5}}],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.blob), "uri": data_uri("application/octet-stream", buf.blob)}],
    }
    write_gltf("tests/data/gltf/transmission_sphere.gltf", doc)


def png_rgba(w, h, pixel):
    """An 8-bit RGBA PNG: pixel(x, y) = (r, g, b, a)."""
    return png(w, h, pixel, colour_type=6)


def fence_png():
    """16 x 16: green-brown slats, 2 x 2 holes (alpha 0) on a 4-texel grid."""
    def texel(x, y):
        hole = x % 4 >= 2 and y % 4 >= 2
        return (110, 150, 60, 0) if hole else (120 + 8 * (y % 4), 150, 60, 255)
    return png_rgba(16, 16, texel)


def alpha_masked():
    uvs = []
    pos, idx = uv_sphere(uvs=uvs)
    # The fence: x in [-1.1, 1.1], y in [0.4, 1.6], z = 0.6, facing +z; uv
    # (0, 0) at its top-left corner, the texture twice across.
    fence = [[-1.1, 1.6, 0.6], [-1.1, 0.4, 0.6], [1.1, 0.4, 0.6], [1.1, 1.6, 0.6]]
    fence_uv = [[0, 0], [0, 2], [2, 2], [2, 0]]
    quad_idx = [0, 1, 2, 0, 2, 3]
    # The blended pane: x in [0.5, 1.6], y in [0.1, 1.0], z = 1.4.
    pane = [[0.5, 1.0, 1.4], [0.5, 0.1, 1.4], [1.6, 0.1, 1.4], [1.6, 1.0, 1.4]]
    floor = [[-3, 0, -2], [3, 0, -2], [3, 0, 3], [-3, 0, 3]]
    floor_idx = [0, 2, 1, 0, 3, 2]
    buf = Buffer()
    add = buf.add
    sp = add(vec3(pos), len(pos), "VEC3", 5126, 34962, ([-1, -1, -1], [1, 1, 1]))
    sn = add(vec3(pos), len(pos), "VEC3", 5126, 34962)
    si = add(u16(idx), len(idx), "SCALAR", 5123, 34963)
    fp = add(vec3(fence), 4, "VEC3", 5126, 34962, ([-1.1, 0.4, 0.6], [1.1, 1.6, 0.6]))
    ft = add(vec2(fence_uv), 4, "VEC2", 5126, 34962)
    qi = add(u16(quad_idx), 6, "SCALAR", 5123, 34963)
    pp = add(vec3(pane), 4, "VEC3", 5126, 34962, ([0.5, 0.1, 1.4], [1.6, 1.0, 1.4]))
    gp = add(vec3(floor), 4, "VEC3", 5126, 34962, ([-3, 0, -2], [3, 0, 3]))
    gi = add(u16(floor_idx), 6, "SCALAR", 5123, 34963)
    materials = [
        {"name": "fence", "alphaMode": "MASK", "alphaCutoff": 0.5, "doubleSided": True,
         "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0, "roughnessFactor": 0.8,
                                  "baseColorTexture": {"index": 0}}},
        {"name": "blended pane", "alphaMode": "BLEND", "doubleSided": True,
         "pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.5, 0.9, 0.35], "metallicFactor": 0,
                                  "roughnessFactor": 0.3}},
        {"name": "orange sphere", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.45, 0.15, 1],
                                                           "metallicFactor": 0, "roughnessFactor": 0.5}},
        {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1],
                                                   "metallicFactor": 0, "roughnessFactor": 1}},
    ]
    meshes = [
        {"primitives": [{"attributes": {"POSITION": fp, "TEXCOORD_0": ft}, "indices": qi, "material": 0}]},
        {"primitives": [{"attributes": {"POSITION": pp}, "indices": qi, "material": 1}]},
        {"primitives": [{"attributes": {"POSITION": sp, "NORMAL": sn}, "indices": si, "material": 2}]},
        {"primitives": [{"attributes": {"POSITION": gp}, "indices": gi, "material": 3}]},
    ]
    nodes = [
        {"mesh": 0},
        {"mesh": 1},
        {"mesh": 2, "scale": [0.45] * 3, "translation": [-0.3, 0.45, -0.3]},
        {"mesh": 3},
        # 22 degrees down.
        {"camera": 0, "translation": [0, 2.6, 4.6], "rotation": [-0.190809, 0, 0, 0.981627]},
        {"translation": [0.6, 3.4, -0.8], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    ]
    doc = {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_pbr_test_models.py"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 3000}]}},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "samplers": [{"wrapS": 10497, "wrapT": 10497}],
        "images": [{"uri": data_uri("image/png", fence_png())}],
        "textures": [{"source": 0, "sampler": 0}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 1.0}}],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.blob), "uri": data_uri("application/octet-stream", buf.blob)}],
    }
    # The texture alone: a seed of the texture fuzz target (RGBA).
    with open("tests/data/textured/alpha_holes.png", "wb") as f:
        f.write(fence_png())
    write_gltf("tests/data/gltf/alpha_masked.gltf", doc)


def brick_normal_png():
    # Bricks 16 x 8 texels in rows offset by half a brick; a 2-texel bevel
    # at each brick edge tilts the normal 45 degrees away from the brick
    # (x along +u, y up the image, i.e. towards -v: glTF's convention).
    def pixel(x, y):
        row = y // 8
        bx, by = (x + 8 * (row % 2)) % 16, y % 8
        dx = -1 if bx < 2 else (1 if bx >= 14 else 0)
        dy = 1 if by < 2 else (-1 if by >= 6 else 0)
        n = [dx, dy, 1.0]
        ln = math.sqrt(sum(c * c for c in n))
        return tuple(round(255 * (0.5 + 0.5 * c / ln)) for c in n)
    return png(32, 32, pixel)


def normal_mapped():
    uvs = []
    pos, idx = uv_sphere(uvs=uvs)
    # The panel: x in [-1.5, 1.5], y in [-1, 1], z = 0, facing +z; uv (0, 0)
    # at its top-left corner, two repeats across.
    panel = [[-1.5, 1, 0], [-1.5, -1, 0], [1.5, -1, 0], [1.5, 1, 0]]
    panel_uv = [[0, 0], [0, 2], [3, 2], [3, 0]]
    panel_idx = [0, 1, 2, 0, 2, 3]
    buf = Buffer()
    add = buf.add
    sp = add(vec3(pos), len(pos), "VEC3", 5126, 34962, ([-1, -1, -1], [1, 1, 1]))
    sn = add(vec3(pos), len(pos), "VEC3", 5126, 34962)
    st = add(vec2(uvs), len(uvs), "VEC2", 5126, 34962)
    si = add(u16(idx), len(idx), "SCALAR", 5123, 34963)
    pp = add(vec3(panel), 4, "VEC3", 5126, 34962, ([-1.5, -1, 0], [1.5, 1, 0]))
    pn = add(vec3([[0, 0, 1]] * 4), 4, "VEC3", 5126, 34962)
    pt = add(vec2(panel_uv), 4, "VEC2", 5126, 34962)
    ptan = add(b"".join(struct.pack("<4f", 1, 0, 0, 1) for _ in range(4)), 4, "VEC4", 5126, 34962)
    pi = add(u16(panel_idx), 6, "SCALAR", 5123, 34963)
    materials = [
        {"name": "brick panel",
         "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.4, 0.3, 1], "metallicFactor": 0, "roughnessFactor": 0.6},
         "normalTexture": {"index": 0}},
        {"name": "brick sphere",
         "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.85, 1], "metallicFactor": 0.5, "roughnessFactor": 0.4},
         "normalTexture": {"index": 0, "scale": 1.5,
                           "extensions": {"KHR_texture_transform": {"scale": [3, 2]}}}},
    ]
    meshes = [
        {"primitives": [{"attributes": {"POSITION": pp, "NORMAL": pn, "TEXCOORD_0": pt, "TANGENT": ptan},
                         "indices": pi, "material": 0}]},
        {"primitives": [{"attributes": {"POSITION": sp, "NORMAL": sn, "TEXCOORD_0": st}, "indices": si,
                         "material": 1}]},
    ]
    nodes = [
        {"mesh": 0},
        {"mesh": 1, "scale": [0.55] * 3, "translation": [0.7, -0.35, 0.7]},
        {"camera": 0, "translation": [0, 0, 4]},
        {"translation": [-2.5, 1.5, 1.2], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    ]
    doc = {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_pbr_test_models.py"},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_texture_transform"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 4000}]}},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "samplers": [{"wrapS": 10497, "wrapT": 10497}],
        "images": [{"uri": data_uri("image/png", brick_normal_png())}],
        "textures": [{"source": 0, "sampler": 0}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.75, "znear": 0.1, "aspectRatio": 1.0}}],
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.blob), "uri": data_uri("application/octet-stream", buf.blob)}],
    }
    write_gltf("tests/data/gltf/normal_mapped.gltf", doc)


def main():
    spheres()
    textured()
    transmission()
    alpha_masked()
    normal_mapped()


if __name__ == "__main__":
    main()
