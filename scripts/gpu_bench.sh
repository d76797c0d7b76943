#!/usr/bin/env bash
# scripts/gpu_bench.sh — kdray's GPU path on the machine it runs on: one
# Markdown table (and the raw figures) with the adapter, the bunny under one
# area light at three sizes of equal rays, the path-traced Cornell box at
# three depths, the ray kernel's primary and random rays, issue 29's two
# images, the workgroup stack and the all-features kernel against the
# defaults, and the CPU backend on every image with `kdray diff` between
# the two. docs/bench/gpu_bench.md says how to read it.
#
# Usage: scripts/gpu_bench.sh [--quick | --scale S] [--out DIR] [--bin DIR]
#   --scale S  every image side × S (0 < S <= 1; the sample counts stay, so
#              the three bunny sizes still trace equal rays). Default 1: a
#              hardware GPU, under 5 minutes with prebuilt binaries.
#   --quick    --scale 0.125: lavapipe (software Vulkan), a few minutes.
#   --out DIR  where the table, JSON lines and images go
#              (default target/gpu_bench).
#   --bin DIR  where kdray and examples/gpu_hw are (default target/release):
#              cargo build --release && cargo build --release --example gpu_hw
#
# The GPU renders run in examples/gpu_hw (the renderer `kdray render
# --backend gpu` uses, plus its submission figures); the CPU renders are
# `kdray render --backend cpu`. Every GPU figure is the render alone (no
# load, build or kernel compile); each row is one run (on a shared or
# throttling machine, run the script twice and compare).
set -euo pipefail

scale=1
out=target/gpu_bench
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="$root/target/release"
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) scale=0.125 ;;
    --scale) scale="$2"; shift ;;
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    -h|--help) sed -n '2,26p' "$0"; exit 0 ;;
    *) echo "gpu_bench.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
if ! awk -v s="$scale" 'BEGIN { exit !(s > 0 && s <= 1) }'; then
  echo "gpu_bench.sh: --scale must be in (0, 1], not $scale" >&2
  exit 2
fi
kdray="$bin/kdray"
hw="$bin/examples/gpu_hw"
for b in "$kdray" "$hw"; do
  if [ ! -x "$b" ]; then
    echo "gpu_bench.sh: $b not found: cargo build --release && cargo build --release --example gpu_hw (or --bin DIR)" >&2
    exit 2
  fi
done
mkdir -p "$out"
out="$(cd "$out" && pwd)"
# Scene files find their meshes relative to themselves; the ray sets look
# in scenes/meshes, then /work/shared/meshes.
cd "$root"
export NODEVICE_SELECT=1
log="$out/figures.jsonl"
: > "$log"
started=$(date +%s)

side() { awk -v n="$1" -v s="$scale" 'BEGIN { v = int(n * s + 0.5); if (v < 8) v = 8; print v }'; }
# A numeric field of a one-line JSON object.
field() { sed -n "s/.*\"$2\": *\([-0-9.e+]*\).*/\1/p" <<< "$1" | head -1; }
sfield() { sed -n "s/.*\"$2\": *\"\([^\"]*\)\".*/\1/p" <<< "$1" | head -1; }

rows=()
# gpu NAME SCENE W H SPP DEPTH [ENV...]: a GPU render; prints its JSON line.
gpu() {
  local name=$1 scene=$2 w=$3 h=$4 spp=$5 depth=$6
  shift 6
  local line
  line=$(env "$@" "$hw" render "scenes/$scene" "$w" "$h" "$spp" "$depth" "$out/$name-gpu.exr")
  echo "$line" >> "$log"
  echo "$line"
}
# cpu NAME SCENE W H SPP DEPTH: the CPU render of the same image; prints
# its render ms, Mrays/s and the diff against the GPU image.
cpu() {
  local name=$1 scene=$2 w=$3 h=$4 spp=$5 depth=$6
  "$kdray" render "scenes/$scene" --backend cpu -q --width "$w" --height "$h" --spp "$spp" \
    --max-depth "$depth" -o "$out/$name-cpu.exr" --stats-json "$out/$name-cpu.json"
  local js diff
  js=$(tr -d '\n' < "$out/$name-cpu.json")
  diff=$("$kdray" diff "$out/$name-gpu.exr" "$out/$name-cpu.exr" 2>/dev/null | head -1)
  echo "{\"cpu\": \"$name\", \"render_ms\": $(field "$js" render_ms), \"rays\": $(field "$js" rays), \"diff\": \"$diff\"}" >> "$log"
  printf '%s|%s|%s' "$(awk -v m="$(field "$js" render_ms)" 'BEGIN { printf "%.1f", m }')" \
    "$(awk -v r="$(field "$js" rays_per_s)" 'BEGIN { printf "%.2f", r / 1e6 }')" "$(short_diff "$diff")"
}
# The first line of `kdray diff`, short: identical, or RMSE and FLIP.
short_diff() {
  case "$1" in
    *"identical images"*) echo "identical" ;;
    *) sed -n 's/.*RMSE \([0-9.e+-]*\).*FLIP mean \([0-9.e+-]*\).*/RMSE \1, FLIP \2/p' <<< "$1" ;;
  esac
}
ms() { awk -v m="$1" 'BEGIN { printf "%.1f", m }'; }
# row NAME SCENE W H SPP DEPTH [ENV...]: GPU and CPU, one table row.
row() {
  local name=$1 scene=$2 w=$3 h=$4 spp=$5 depth=$6
  local g c
  g=$(gpu "$@")
  c=$(cpu "$name" "$scene" "$w" "$h" "$spp" "$depth")
  IFS='|' read -r cms cmr cdiff <<< "$c"
  rows+=("| $name | ${w}×${h} | $spp | $depth | $(ms "$(field "$g" render_ms)") | $(field "$g" mrays_per_s) | $(field "$g" submissions) | $(ms "$(field "$g" longest_submission_ms)") | $(field "$g" copies) | $cms | $cmr | $cdiff |")
  echo "$name: gpu $(ms "$(field "$g" render_ms)") ms ($(field "$g" mrays_per_s) Mrays/s), cpu $cms ms; $cdiff" >&2
  last_gpu="$g"
}

echo "adapters:" >&2
"$kdray" adapters >&2 || true

# 1. The bunny under one area light at three sizes of equal rays
#    (320×240×108 = 1920×1080×4 = 3840×2160×1 camera samples).
for spec in "320 240 108" "1920 1080 4" "3840 2160 1"; do
  set -- $spec
  w=$(side "$1"); h=$(side "$2")
  row "bunny_${1}x${2}" bunny_direct.toml "$w" "$h" "$3" 1
  eval "mr_bunny_$1=$(field "$last_gpu" mrays_per_s)"
done
adapter=$(sfield "$last_gpu" adapter)

# 2. The path-traced Cornell box at 1920² and depths 1, 4, 8.
c=$(side 1920)
for d in 1 4 8; do
  row "cornell_path_1920_d$d" cornell_path.toml "$c" "$c" 2 "$d"
  eval "mr_path_d$d=$(field "$last_gpu" mrays_per_s)"
done

# 3. The ray kernel: primary and random rays on the bunny (GPU and CPU).
rw=$(side 640); rh=$(side 480)
"$hw" rays bunny00.obj "$rw" "$rh" > "$out/rays.jsonl"
cat "$out/rays.jsonl" >> "$log"
prim=$(grep '"primary"' "$out/rays.jsonl")
rand=$(grep '"random"' "$out/rays.jsonl")
mr_random=$(field "$rand" gpu_mrays_per_s)

# 4. Issue 29's images: the bunny at 1920×1080, 16 spp; the path-traced
#    Cornell box at 1024², 64 spp (max_depth 8).
bw=$(side 1920); bh=$(side 1080); cb=$(side 1024)
row bunny_1080p_16spp bunny_direct.toml "$bw" "$bh" 16 1
ms_bunny=$(field "$last_gpu" render_ms)
default_kernel="$(sfield "$last_gpu" stack) stack, $(sfield "$last_gpu" push) push"
case "$(sfield "$last_gpu" push)" in
  BranchFree) other_push=conditional ;;
  *) other_push=branch-free ;;
esac
row cornell_path_1024_64spp cornell_path.toml "$cb" "$cb" 64 8
ms_cornell=$(field "$last_gpu" render_ms)

# 5. The workgroup stack, the other stack push and the all-features kernel
#    on the same two.
variants=()
for v in "workgroup_stack KDRAY_GPU_STACK=workgroup" "${other_push}_push KDRAY_GPU_STACK_PUSH=$other_push" \
  "all_features KDRAY_GPU_ALL_FEATURES=1"; do
  set -- $v
  g=$(gpu "bunny_1080p_16spp_$1" bunny_direct.toml "$bw" "$bh" 16 1 "$2")
  gb=$(field "$g" render_ms); kb="$(sfield "$g" stack) stack, $(sfield "$g" push) push"
  g=$(gpu "cornell_path_1024_64spp_$1" cornell_path.toml "$cb" "$cb" 64 8 "$2")
  gc=$(field "$g" render_ms)
  db=$(short_diff "$("$kdray" diff "$out/bunny_1080p_16spp_$1-gpu.exr" "$out/bunny_1080p_16spp-gpu.exr" 2>/dev/null | head -1)")
  dc=$(short_diff "$("$kdray" diff "$out/cornell_path_1024_64spp_$1-gpu.exr" "$out/cornell_path_1024_64spp-gpu.exr" 2>/dev/null | head -1)")
  variants+=("| $1 ($kb) | $(ms "$gb") | $(awk -v a="$gb" -v b="$ms_bunny" 'BEGIN { printf "%.2f", a / b }') | $(ms "$gc") | $(awk -v a="$gc" -v b="$ms_cornell" 'BEGIN { printf "%.2f", a / b }') | $db; $dc |")
  eval "ratio_$1=$(awk -v a="$gc" -v b="$ms_cornell" -v c="$gb" -v d="$ms_bunny" 'BEGIN { r = a / b; s = c / d; printf "%.3f", (r > s ? r : s) }')"
done

verdict() { awk -v x="$1" -v t="$2" 'BEGIN { print (x < t ? "**yes**" : "no") }'; }
verdict_over() { awk -v x="$1" -v t="$2" 'BEGIN { print (x > t ? "**yes**" : "no") }'; }
r_size=$(awk -v a="$mr_bunny_320" -v b="$mr_bunny_1920" 'BEGIN { printf "%.2f", a / b }')
r_wave=$(awk -v a="$mr_path_d8" -v b="$mr_random" 'BEGIN { printf "%.2f", a / b }')
r_depth=$(awk -v a="$mr_path_d8" -v b="$mr_path_d1" 'BEGIN { printf "%.2f", a / b }')

md="$out/gpu_bench.md"
{
  echo "# kdray GPU bench ($(date -u +%Y-%m-%d), scale $scale)"
  echo
  echo "Adapter: \`$adapter\`"
  echo
  echo "Command: \`scripts/gpu_bench.sh --scale $scale\` ($(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo '?'), $(nproc) CPU threads); raw figures in \`figures.jsonl\`; how to read it: \`docs/bench/gpu_bench.md\`."
  echo
  echo "| image | size | spp | max depth | GPU ms | GPU Mrays/s | submissions | longest submission ms | copies | CPU ms | CPU Mrays/s | GPU vs CPU |"
  echo "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "| ray kernel (bunny, ${rw}×${rh} rays) | GPU Mrays/s | CPU Mrays/s ($(field "$prim" cpu_threads) threads) |"
  echo "|---|---:|---:|"
  echo "| primary | $(field "$prim" gpu_mrays_per_s) | $(field "$prim" cpu_mrays_per_s) |"
  echo "| random | $(field "$rand" gpu_mrays_per_s) | $(field "$rand" cpu_mrays_per_s) |"
  echo
  echo "| kernel | bunny 1080p 16 spp ms | × default | Cornell 1024² 64 spp ms | × default | images vs default (bunny; Cornell) |"
  echo "|---|---:|---:|---:|---:|---|"
  echo "| default ($default_kernel) | $(ms "$ms_bunny") | 1.00 | $(ms "$ms_cornell") | 1.00 | |"
  printf '%s\n' "${variants[@]}"
  echo
  echo "| rule (docs/bench/gpu_bench.md) | measured | act? |"
  echo "|---|---:|---|"
  echo "| submission sizing first: 320×240 under 0.5× the rays/s of 1080p | $r_size× | $(verdict "$r_size" 0.5) |"
  echo "| wavefront: path rays/s (1920², depth 8) under 0.3× the random-ray kernel's | $r_wave× | $(verdict "$r_wave" 0.3) |"
  echo "| wavefront: path rays/s halves from depth 1 to 8 | $r_depth× | $(verdict "$r_depth" 0.5) |"
  echo "| wavefront: all-features kernel over 1.3× the specialized one's time | ${ratio_all_features}× | $(verdict_over "$ratio_all_features" 1.3) |"
  echo
  echo "Total time of the script: $(( $(date +%s) - started )) s."
} > "$md"
cat "$md"
