#!/usr/bin/env bash
# Rough materials against Mitsuba 3 and the roughness sweep (issue 30).
# Writes docs/bench/rough/: the scenes (make_scenes.py), mitsuba_rXXX.log
# (scripts/mitsuba_compare.py's output, --check: means within 1 %, FLIP at
# 256 spp against Mitsuba's 2048-spp image at most 1.5x Mitsuba's own),
# mitsuba_rXXX.png (kdray | Mitsuba at 2048 spp) and sweep_{cpu,gpu}.png
# (roughness 0, 0.1, 0.3, 0.6, 1 left to right; path traced, 64 spp)
# and sweep_gpu_vs_cpu.log (kdray diff of the two backends' images).
#
#   python3 -m venv /work/venvs/mitsuba && /work/venvs/mitsuba/bin/pip install mitsuba numpy
#   apt-get install libllvm19          # Mitsuba's llvm_ad_rgb variant
#   cargo build --release
#   PYTHON=/work/venvs/mitsuba/bin/python docs/bench/rough/run.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
PY=${PYTHON:-python3}
KD=${KDRAY:-target/release/kdray}
D=docs/bench/rough
OUT=${OUT:-target/rough}
mkdir -p "$OUT"
"$PY" $D/make_scenes.py
status=0
for r in 010 030 060; do
    "$PY" scripts/mitsuba_compare.py $D/mitsuba_r$r.toml --spp 2048 --noise-spp 256 \
        --variant llvm_ad_rgb --kdray "$KD" --out "$OUT/r$r" --check | tee $D/mitsuba_r$r.log || status=1
    "$PY" $D/montage.py $D/mitsuba_r$r.png "$OUT/r$r/kdray_ref.exr" "$OUT/r$r/mitsuba_ref.exr"
done
for b in cpu gpu; do
    imgs=()
    for r in 000 010 030 060 100; do
        "$KD" render $D/sweep_r$r.toml --backend $b --spp 64 -q -o "$OUT/sweep_${b}_r$r.exr"
        imgs+=("$OUT/sweep_${b}_r$r.exr")
    done
    "$PY" $D/montage.py $D/sweep_$b.png "${imgs[@]}"
done
# GPU against CPU, same seeds: rounding only.
for r in 000 010 030 060 100; do
    echo "roughness $r: $("$KD" diff "$OUT/sweep_cpu_r$r.exr" "$OUT/sweep_gpu_r$r.exr" | head -1)"
done | tee $D/sweep_gpu_vs_cpu.log
exit $status
