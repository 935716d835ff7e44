#!/usr/bin/env bash
# The GPU benchmark on a lent device machine, in one call (the README, on `bench`): run by the `device` tool from
# the repository root with `.device` and `.gl` carried (scripts/prepare_device.sh makes them); writes its JSON
# and log to $OUT (at most 9 minutes). DEVICE_BENCH_SIZES and DEVICE_BENCH_LARGE override the sphere counts (a
# quick check on a software adapter: DEVICE_BENCH_SIZES=1e3 DEVICE_BENCH_LARGE=2e3).
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/device}
mkdir -p "$OUT"
log="$OUT/device_bench.log"
if [ -d .gl ] && ls .gl/*.deb >/dev/null 2>&1; then
  for f in .gl/*.deb; do dpkg -x "$f" /; done
  ldconfig
fi
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
[ -f "$icd" ] && export VK_DRIVER_FILES=$icd
export WGPU_BACKEND=${WGPU_BACKEND:-vulkan}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
bin=.device/wgdem
[ -x "$bin" ] || bin=target/release/wgdem
{
  date -u
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1 || echo "no nvidia-smi"
  nproc
} >"$log"
sizes=${DEVICE_BENCH_SIZES:-1e4 1e5 1e6}
large=${DEVICE_BENCH_LARGE:-4e6,1e7}
# The standard protocol (settle 3000 steps, then 2000 / 1000 / 200 timed steps, median of 3) on the GPU, one size a
# command so that a size that runs out of time keeps the others' results. At most 6 files come back from $OUT.
for n in $sizes; do
  timeout 120 "$bin" bench --backend gpu --n "$n" --json --csv /tmp/bench.csv >"$OUT/gpu_$n.json" 2>>"$log" ||
    echo "gpu $n: exit $?" >>"$log"
done
# Up to 1e7 spheres: a shorter settle (the bed still falling, as in BENCHMARKS.md's 1e6 look) and one repeat.
[ "$large" = none ] || timeout 120 "$bin" bench --backend gpu --n "$large" --settle 1000 --steps 200 --repeats 1 \
  --json --csv /tmp/bench.csv >"$OUT/gpu_large.json" 2>>"$log" || echo "large: exit $?" >>"$log"
# The CPU engine on the machine's cores, for the same machine's row.
timeout 60 "$bin" bench --backend cpu --n "${sizes%% *}" --json --csv /tmp/bench.csv >"$OUT/cpu.json" 2>>"$log" ||
  echo "cpu: exit $?" >>"$log"
date -u >>"$log"
