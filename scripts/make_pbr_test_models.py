#!/usr/bin/env python3
"""Writes the glTF test models of issue 31 (run from the repository root):

    python3 scripts/make_pbr_test_models.py

- tests/data/gltf/pbr_spheres.gltf: a 5 x 5 grid of UV spheres over
  metallic (rows, 0 at the bottom to 1 at the top) x roughness (columns,
  0 on the left to 1 on the right), base colour (0.9, 0.55, 0.25), like
  Khronos' MetalRoughSpheres (which cannot be fetched here), with a
  camera and a point light, on a grey floor.

Buffers are embedded as base64 data URIs (self-contained text). Standard
library only.
"""
import base64
import json
import math
import struct

STEPS = 5


def uv_sphere(rings=12, segments=24):
    """Positions (= normals) and u16 indices of the unit sphere, wound
    counter-clockwise seen from outside."""
    pos, idx = [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segments + 1):
            ph = 2 * math.pi * j / segments
            pos.append([math.sin(th) * math.cos(ph), math.cos(th), -math.sin(th) * math.sin(ph)])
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


def main():
    pos, idx = uv_sphere()
    floor = [[-4, 0, -3], [4, 0, -3], [4, 0, 3], [-4, 0, 3]]
    floor_idx = [0, 2, 1, 0, 3, 2]
    blob = b""
    views, accessors = [], []

    def add(data, count, kind, ctype, target, minmax=None):
        nonlocal blob
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target})
        blob += data + b"\0" * (-len(data) % 4)
        a = {"bufferView": len(views) - 1, "componentType": ctype, "count": count, "type": kind}
        if minmax:
            a["min"], a["max"] = minmax
        accessors.append(a)
        return len(accessors) - 1

    vec3 = lambda vs: b"".join(struct.pack("<3f", *v) for v in vs)
    u16 = lambda vs: struct.pack("<%dH" % len(vs), *vs)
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
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
    }
    with open("tests/data/gltf/pbr_spheres.gltf", "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
