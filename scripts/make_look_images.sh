#!/usr/bin/env bash
# Makes the images of docs/look/ (README, "Tone mapping" and "Denoising")
# and docs/look/errors.txt: scenes/cornell_path.toml (its orange light,
# radiance [17, 12, 4], in view) through each tone curve; noisy 8 spp,
# denoised 8 spp and noisy 64 spp, each with its error against a 512-spp
# reference. Needs a kdray built with --features denoise (README,
# "Denoising"). Usage: scripts/make_look_images.sh [KDRAY]
set -euo pipefail
cd "$(dirname "$0")/.."
k="${1:-target/release/kdray}"
out=docs/look
mkdir -p "$out"
scene=scenes/cornell_path.toml
c=(--backend cpu -q)
for curve in standard agx aces reinhard; do
    "$k" render "$scene" "${c[@]}" --spp 128 --tonemap "$curve" -o "$out/tonemap-$curve.png"
done
ref=$(mktemp -d)/reference.exr
"$k" render "$scene" "${c[@]}" --spp 512 --seed 4242 -o "$ref"
"$k" render "$scene" "${c[@]}" --spp 512 --seed 4242 -o "$out/reference-512spp.png"
{
    echo "# scripts/make_look_images.sh: errors against the 512-spp reference (linear radiance)"
    echo "noisy 8 spp:    $("$k" render "$scene" "${c[@]}" --spp 8 --seed 2 --reference "$ref" -o "$out/noisy-8spp.png")"
    echo "denoised 8 spp: $("$k" render "$scene" "${c[@]}" --spp 8 --seed 2 --denoise --reference "$ref" -o "$out/denoised-8spp.png")"
    echo "noisy 64 spp:   $("$k" render "$scene" "${c[@]}" --spp 64 --seed 1 --reference "$ref" -o "$out/noisy-64spp.png")"
} | tee "$out/errors.txt"
rm -f "$ref"
