#!/usr/bin/env bash
# Makes docs/bench/long_renders.md and the files under docs/bench/long_renders/
# (issue 33): adaptive sampling against uniform sampling at equal time on three
# scenes (`kdray converge --adaptive`), and how closely `render --time-limit`
# keeps its limit. Run from the repository root:
#
#     cargo build --release && bash docs/bench/long_renders/run.sh
#
# Everything in the .md is written by this script from the commands' own
# outputs; nothing is typed by hand. KDRAY (default target/release/kdray)
# names the binary; BUDGET (default 15) the seconds of render time per curve.
set -euo pipefail
cd "$(dirname "$0")/../../.."
KDRAY=${KDRAY:-target/release/kdray}
BUDGET=${BUDGET:-15}
OUT=docs/bench/long_renders
MD=docs/bench/long_renders.md
mkdir -p "$OUT"

# Three scenes: the path-traced Cornell box (noise everywhere, brightest at
# the light and the glass: little for adaptive sampling to save), the glass
# scene (whitted; a flat sky behind a glass sphere and an area-lit floor), and
# the bunny (whitted; a smooth mesh under a 3×3-sampled area light, a flat
# dark background around it).
SCENES=(
    "cornell_path 128 128"
    "glass 160 120"
    "bunny 160 120"
)

{
    echo "# Long renders: adaptive sampling and time limits"
    echo
    echo "Written by \`bash $OUT/run.sh\` ($(git rev-parse --short HEAD)$(git diff --quiet HEAD -- src shaders || echo ', with uncommitted changes'));"
    echo "$("$KDRAY" --version), CPU backend, $(nproc) cores; load average"
    echo "at the start: $(cut -d' ' -f1-3 /proc/loadavg). The machine is shared with other work: times move"
    echo "with its load, so each comparison is also given at equal rays traced, which"
    echo "the load does not change (but which leaves out adaptive sampling's own work,"
    echo "which the times include)."
    echo
    echo "## Adaptive against uniform sampling at equal time"
    echo
    echo "Per scene: \`kdray converge SCENE --backend cpu --adaptive --time-budget $BUDGET"
    echo "--reference-spp 2048\` (uniform checkpoints at 1, 2, 4, … spp; the adaptive curve"
    echo "divides its threshold, from 0.5, by √2 at each checkpoint; both capped at 512 spp, a"
    echo "quarter of the reference's; the reference's own noise is subtracted). The"
    echo "table row is the adaptive curve's last checkpoint before any tile reached the"
    echo "cap, against the uniform curve interpolated (log-log) at the same time. A"
    echo "ratio below 1 means adaptive sampling has the lower error."
    echo
} > "$MD"

for entry in "${SCENES[@]}"; do
    read -r name w h <<< "$entry"
    dir="$OUT/$name"
    echo "== $name" >&2
    "$KDRAY" converge "scenes/$name.toml" --backend cpu --adaptive --time-budget "$BUDGET" \
        --reference-spp 2048 --width "$w" --height "$h" --out "$dir" > "$dir.log" 2> "$dir.err" \
        || { cat "$dir.err" >&2; exit 1; }
    {
        echo "### $name ($w×$h)"
        echo
        tail -n +3 "$dir/summary.md"
        echo
        echo "![$name: RMSE against render time]($name/converge.svg)"
        echo
        echo '```text'
        grep -E '^(reference|equal time|time  |cpu)' "$dir.log"
        echo '```'
        echo
    } >> "$MD"
    rm -f "$dir.log" "$dir.err" "$dir/reference.exr"
done

{
    echo "## \`render --time-limit\`: the limit kept"
    echo
    echo "\`kdray render scenes/cornell_path.toml --backend cpu --width 128 --height 128"
    echo "--spp 1000000 --time-limit T --stats-json …\`: whole passes until the time is up"
    echo "(a pass that would end past the limit is not started; steps shrink to a"
    echo "quarter of what is left). Render time is \`render_ms\`, the command's whole"
    echo "time \`wall_ms\` (loading, the tree and writing the image included)."
    echo
    echo "| --time-limit | spp done | render time (s) | over the limit (s) | whole command (s) |"
    echo "|---|---|---|---|---|"
} >> "$MD"
for t in 2 5 10 20; do
    json="$OUT/time_limit_$t.json"
    "$KDRAY" render scenes/cornell_path.toml --backend cpu --width 128 --height 128 --spp 1000000 \
        --time-limit "${t}s" -q -o "$OUT/time_limit.exr" --stats-json "$json" > /dev/null
    python3 - "$json" "$t" >> "$MD" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
t = float(sys.argv[2])
r = s["render_ms"] / 1e3
print(f"| {t:g} s | {s['spp_done']} | {r:.3f} | {r - t:+.3f} | {s['wall_ms'] / 1e3:.3f} |")
PY
    rm -f "$json"
done
rm -f "$OUT/time_limit.exr"
echo >> "$MD"
echo "wrote $MD" >&2
