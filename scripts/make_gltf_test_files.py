#!/usr/bin/env python3
"""Writes the glTF files the tests read (run from the repository root):

    python3 scripts/make_gltf_test_files.py

- tests/data/gltf/nodes_camera.gltf (and .glb, the same scene with its
  buffer in the binary chunk): a small scene with a node hierarchy
  (translations, a rotation, a mirroring scale), three cubes of different
  materials, a floor without normals or indices, an emissive lamp facing
  down, a camera, a point light,
  a spot light and a line primitive (the last two are warned and skipped);
- tests/bad_input/gltf_*.gltf: hostile files, each with one problem
  (tests/bad_input.rs lists the message each must give).

Buffers are embedded as base64 data URIs, so every file is self-contained
text. Standard library only.
"""
import base64
import copy
import json
import math
import os
import struct


def cube():
    """24 vertices (4 per face, flat normals) and 36 u16 indices of the cube
    [-0.5, 0.5]^3, wound counter-clockwise seen from outside."""
    pos, nrm, idx = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = [0.0, 0.0, 0.0]
            n[axis] = sign
            u = [0.0, 0.0, 0.0]
            v = [0.0, 0.0, 0.0]
            u[(axis + 1) % 3] = 0.5
            v[(axis + 2) % 3] = 0.5
            c = [0.5 * x for x in n]
            corners = []
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                corners.append([c[i] + su * u[i] + sv * v[i] for i in range(3)])
            base = len(pos)
            pos += corners
            nrm += [n] * 4
            # (u × v) points along +axis: flip the winding for the − face.
            tri = [0, 1, 2, 0, 2, 3] if sign > 0 else [0, 2, 1, 0, 3, 2]
            idx += [base + t for t in tri]
    return pos, nrm, idx


def floats(vs):
    return b"".join(struct.pack("<3f", *v) for v in vs)


def u16s(vs):
    data = struct.pack("<%dH" % len(vs), *vs)
    return data + b"\0" * (-len(data) % 4)


def data_uri(b):
    return "data:application/octet-stream;base64," + base64.b64encode(b).decode()


def quat_y(deg):
    a = math.radians(deg) / 2
    return [0.0, math.sin(a), 0.0, math.cos(a)]


def quat_x(deg):
    a = math.radians(deg) / 2
    return [math.sin(a), 0.0, 0.0, math.cos(a)]


def scene():
    pos, nrm, idx = cube()
    floor = [[-1, 0, -1], [1, 0, 1], [1, 0, -1], [-1, 0, -1], [-1, 0, 1], [1, 0, 1]]
    lines = [[0, 0, 0], [0, 1, 0]]
    chunks = [floats(pos), floats(nrm), u16s(idx), floats(floor), floats(lines)]
    views, offset = [], 0
    for c in chunks:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(c)})
        offset += len(c)
    blob = b"".join(chunks)

    def acc(view, count, typ, comp=5126, **kw):
        a = {"bufferView": view, "componentType": comp, "count": count, "type": typ}
        a.update(kw)
        return a

    accessors = [
        acc(0, 24, "VEC3", min=[-0.5] * 3, max=[0.5] * 3),
        acc(1, 24, "VEC3"),
        acc(2, 36, "SCALAR", comp=5123),
        acc(3, 6, "VEC3", min=[-1, 0, -1], max=[1, 0, 1]),
        acc(4, 2, "VEC3", min=[0, 0, 0], max=[0, 1, 0]),
    ]
    cube_prim = lambda m: {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": m}
    return {
        "asset": {"version": "2.0", "generator": "kdray scripts/make_gltf_test_files.py"},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior",
                           "KHR_materials_emissive_strength"],
        "buffers": [{"byteLength": len(blob), "uri": data_uri(blob)}],
        "bufferViews": views,
        "accessors": accessors,
        "materials": [
            {"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0,
                                                      "roughnessFactor": 1}},
            {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.1, 0.1, 1], "metallicFactor": 0,
                                                     "roughnessFactor": 0.5}},
            {"name": "gold", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.78, 0.34, 1], "metallicFactor": 1,
                                                      "roughnessFactor": 0.1}},
            {"name": "glass", "pbrMetallicRoughness": {"metallicFactor": 0, "roughnessFactor": 0},
             "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1},
                            "KHR_materials_ior": {"ior": 1.5}}},
            {"name": "lamp", "emissiveFactor": [1.0, 0.9, 0.8],
             "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0},
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}},
        ],
        "meshes": [
            {"name": "red cube", "primitives": [cube_prim(1)]},
            {"name": "floor", "primitives": [{"attributes": {"POSITION": 3}, "material": 0}]},
            {"name": "lines", "primitives": [{"attributes": {"POSITION": 4}, "mode": 1}]},
            {"name": "gold cube", "primitives": [cube_prim(2)]},
            {"name": "glass cube", "primitives": [cube_prim(3)]},
            {"name": "lamp", "primitives": [{"attributes": {"POSITION": 3}, "material": 4}]},
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 1.333}}],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "point", "color": [1, 1, 1], "intensity": 683 * 5},
            {"type": "spot", "color": [1, 1, 1], "intensity": 100, "spot": {}},
        ]}},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "world", "children": [1, 2, 5, 6, 7, 8, 10]},
            {"name": "cubes", "translation": [0, 0.5, 0], "children": [3, 4, 9]},
            {"name": "floor", "mesh": 1, "scale": [4, 1, 4]},
            {"name": "red cube", "mesh": 0, "translation": [-1.2, 0, 0]},
            {"name": "gold cube (mirrored)", "mesh": 3, "translation": [1.2, 0, 0], "rotation": quat_y(45),
             "scale": [-1, 1, 1]},
            {"name": "camera", "camera": 0, "translation": [0, 1.5, 5], "rotation": quat_x(-12)},
            {"name": "key light", "translation": [1, 3, 2], "extensions": {"KHR_lights_punctual": {"light": 0}}},
            {"name": "spot", "translation": [-2, 3, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
            {"name": "lines", "mesh": 2},
            {"name": "glass cube", "mesh": 4, "translation": [0, 0, -1.2], "scale": [0.8, 0.8, 0.8]},
            {"name": "lamp (facing down)", "mesh": 5, "translation": [0, 3, 0], "rotation": quat_x(180),
             "scale": [0.3, 1, 0.3]},
        ],
    }


def write(path, doc):
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def glb(doc):
    """The GLB container of `doc`, its data-URI buffer moved to the BIN chunk."""
    d = copy.deepcopy(doc)
    blob = base64.b64decode(d["buffers"][0].pop("uri").split(",", 1)[1])
    j = json.dumps(d).encode()
    j += b" " * (-len(j) % 4)
    blob += b"\0" * (-len(blob) % 4)
    total = 12 + 8 + len(j) + 8 + len(blob)
    return (b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(j)) + b"JSON" + j
            + struct.pack("<I", len(blob)) + b"BIN\0" + blob)


def bad_cases(good):
    """(file name, the document with one problem)."""
    out = []

    def case(name, edit):
        d = copy.deepcopy(good)
        edit(d)
        out.append((name, d))

    def index_out_of_range(d):
        pos, nrm, idx = cube()
        idx = list(idx)
        idx[7] = 99
        blob = floats(pos) + floats(nrm) + u16s(idx)
        d["buffers"] = [{"byteLength": len(blob), "uri": data_uri(blob)}]
        d["bufferViews"] = d["bufferViews"][:3]
        d["accessors"] = d["accessors"][:3]
        d["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}]
        d["nodes"] = [{"mesh": 0}]
        d["scenes"] = [{"nodes": [0]}]
        d.pop("extensions")

    def truncated_buffer(d):
        blob = base64.b64decode(d["buffers"][0]["uri"].split(",", 1)[1])
        d["buffers"][0]["uri"] = data_uri(blob[: len(blob) // 2])

    def huge_count(d):
        d["accessors"][0]["count"] = 4_000_000_000

    def cycle(d):
        d["nodes"][3]["children"] = [1]

    def wrong_type(d):
        d["accessors"][0]["type"] = "VEC2"

    def missing_bin(d):
        d["buffers"][0]["uri"] = "missing.bin"

    def url(d):
        d["buffers"][0]["uri"] = "https://example.com/cube.bin"

    def nan_transform(d):
        d["nodes"][3]["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1e39, 1]
        d["nodes"][3].pop("translation")

    def no_triangles(d):
        d["scenes"] = [{"nodes": [8]}]
        d["nodes"][0]["children"] = []

    def bad_index_ref(d):
        d["meshes"][0]["primitives"][0]["indices"] = 42

    def negative_alpha_cutoff(d):
        d["materials"][0]["alphaMode"] = "MASK"
        d["materials"][0]["alphaCutoff"] = -0.5

    def unknown_alpha_mode(d):
        d["materials"][0]["alphaMode"] = "CUTOUT"

    case("gltf_index_out_of_range.gltf", index_out_of_range)
    case("gltf_truncated_buffer.gltf", truncated_buffer)
    case("gltf_huge_count.gltf", huge_count)
    case("gltf_node_cycle.gltf", cycle)
    case("gltf_positions_vec2.gltf", wrong_type)
    case("gltf_missing_bin.gltf", missing_bin)
    case("gltf_buffer_url.gltf", url)
    case("gltf_huge_transform.gltf", nan_transform)
    case("gltf_only_lines.gltf", no_triangles)
    case("gltf_accessor_reference.gltf", bad_index_ref)
    case("gltf_alpha_cutoff_negative.gltf", negative_alpha_cutoff)
    case("gltf_alpha_mode_unknown.gltf", unknown_alpha_mode)

    def huge_normal_scale(d):
        # A 1 x 1 PNG (any image: the scale is refused before decoding).
        png = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAIAAACQd1PeAAAADElEQVR4nGNgYGAAAAAEAAH2FzhVAAAAAElFTkSuQmCC")
        d["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png).decode()}]
        d["textures"] = [{"source": 0}]
        d["materials"][0]["normalTexture"] = {"index": 0, "scale": 1e39}

    case("gltf_normal_scale_huge.gltf", huge_normal_scale)
    return out


def main():
    good = scene()
    os.makedirs("tests/data/gltf", exist_ok=True)
    write("tests/data/gltf/nodes_camera.gltf", good)
    with open("tests/data/gltf/nodes_camera.glb", "wb") as f:
        f.write(glb(good))
    for name, doc in bad_cases(good):
        write(os.path.join("tests/bad_input", name), doc)
    with open("tests/bad_input/gltf_not_json.gltf", "w") as f:
        f.write('{"asset": {"version": "2.0"}, "nodes": [\n')


if __name__ == "__main__":
    main()
