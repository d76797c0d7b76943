#!/usr/bin/env python3
"""Reference values of kdray's tone curves (src/tonemap.rs), in float64,
written from the published formulas, independently of the Rust code:

- AgX: three.js `AgXToneMapping` (r160+, src/renderers/shaders/ShaderChunk/
  tonemapping_pars_fragment.glsl.js), exposure 1; GLSL mat3(c0, c1, c2)
  takes columns.
- ACES: Narkowicz 2016, x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14).
- Reinhard: Reinhard et al. 2002 eq. 4 on Rec. 709 luminance, white 4.

Prints `(input, curve, output)` rows; `src/tonemap.rs`'s
`curves_match_the_reference_formulas` holds the numbers this printed.
Run: python3 scripts/tonemap_reference.py
"""
import math

def mat(cols, v):
    return [sum(cols[c][r] * v[c] for c in range(3)) for r in range(3)]

SRGB_TO_REC2020 = [[0.6274, 0.0691, 0.0164], [0.3293, 0.9195, 0.0880], [0.0433, 0.0113, 0.8956]]
REC2020_TO_SRGB = [[1.6605, -0.1246, -0.0182], [-0.5876, 1.1329, -0.1006], [-0.0728, -0.0083, 1.1187]]
INSET = [[0.856627153315983, 0.137318972929847, 0.11189821299995],
         [0.0951212405381588, 0.761241990602591, 0.0767994186031903],
         [0.0482516061458583, 0.101439036467562, 0.811302368396859]]
OUTSET = [[1.1271005818144368, -0.1413297634984383, -0.14132976349843826],
          [-0.11060664309660323, 1.157823702216272, -0.11060664309660294],
          [-0.016493938717834573, -0.016493938717834257, 1.2519364065950405]]
MIN_EV, MAX_EV = -12.47393, 4.026069

def clamp01(x):
    return min(max(x, 0.0), 1.0)

def agx(c):
    v = mat(INSET, mat(SRGB_TO_REC2020, c))
    v = [clamp01((math.log2(max(x, 1e-10)) - MIN_EV) / (MAX_EV - MIN_EV)) for x in v]
    v = [15.5 * x**6 - 40.14 * x**5 + 31.96 * x**4 - 6.868 * x**3 + 0.4298 * x**2 + 0.1191 * x - 0.00232 for x in v]
    v = mat(OUTSET, v)
    v = [max(x, 0.0) ** 2.2 for x in v]
    return [clamp01(x) for x in mat(REC2020_TO_SRGB, v)]

def aces(c):
    return [clamp01(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)) for x in c]

def reinhard(c, white=4.0):
    l = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
    if l <= 0:
        return [0.0, 0.0, 0.0]
    ld = l * (1 + l / white**2) / (1 + l)
    return [clamp01(x * ld / l) for x in c]

INPUTS = [[0.18, 0.18, 0.18], [1.0, 1.0, 1.0], [8.0, 5.0, 2.0], [0.02, 0.5, 3.0], [16.0, 16.0, 16.0]]
for c in INPUTS:
    for name, f in [("agx", agx), ("aces", aces), ("reinhard", reinhard)]:
        print(c, name, ["%.6f" % x for x in f(c)])
