#!/bin/bash
# Issue 18's whole measurement in one run: this checkout (HEAD) against older trees, each a checkout with
# its own .venv and `boostsim build` done (docs/performance.md, "Setup").
#
#   bash benchmarks/measure_speed.sh [BASELINE_TREE ...]    e.g.  /tmp/base18 /tmp/base-e6
#
# Vehicle step and whole-process runs for every tree, then the guidance re-plans of the last baseline
# tree (--tree) and of HEAD, then the Monte Carlo throughput of HEAD (needs `boostsim build --out
# out/build-mc`). Prints the load before each part. Run it with nothing else on the machine.
set -u
unset PYTHONDONTWRITEBYTECODE
H=$(cd "$(dirname "$0")/.." && pwd)
load() { cut -d' ' -f1-3 /proc/loadavg; }
for R in "$@"; do
  for needed in "$R/.venv/bin/python" "$R/.venv/bin/boostsim" "$R/build/Vehicle.fmu" "$R/build/BoostAscent.ssp"; do
    if [ ! -e "$needed" ]; then
      echo "measure_speed.sh: error: baseline tree $R: $needed not found (a checkout with its own .venv and \`boostsim build\` done)" >&2
      exit 2
    fi
  done
done
if [ ! -e "$H/out/build-mc/BoostAscent.ssp" ]; then
  echo "measure_speed.sh: error: $H/out/build-mc/BoostAscent.ssp not found (run \`boostsim build --out out/build-mc\`)" >&2
  exit 2
fi
echo "== start $(date -u +%H:%M:%S) load $(load) HEAD=$(git -C "$H" rev-parse --short HEAD)"
for R in "$@" "$H"; do
  echo "== bench_fmu_step $R $(date -u +%H:%M:%S) load $(load)"
  (cd "$R" && "$R/.venv/bin/python" "$H/benchmarks/bench_fmu_step.py" "$R/build/Vehicle.fmu" --steps 1000 --step 0.1 \
      --repeat 5 --set theta_T=1.2 --set throttle=1)
done
for R in "$@" "$H"; do
  echo "== bench_mission $R $(date -u +%H:%M:%S) load $(load)"
  (cd "$R" && "$R/.venv/bin/python" "$H/benchmarks/bench_mission.py" "$R/build/BoostAscent.ssp" \
      "$R/build/BoostAscent-CGuidance.ssp" --repeat 5 --boostsim "$R/.venv/bin/boostsim" --ecos)
done
cd "$H"
if [ $# -gt 0 ]; then
  echo "== bench_guidance --tree ${!#} $(date -u +%H:%M:%S) load $(load)"
  .venv/bin/python benchmarks/bench_guidance.py --repeat 7 --steps 300 --tree "${!#}"
fi
echo "== bench_guidance HEAD $(date -u +%H:%M:%S) load $(load)"
.venv/bin/python benchmarks/bench_guidance.py --repeat 7 --steps 300
echo "== bench_mc HEAD $(date -u +%H:%M:%S) load $(load)"
.venv/bin/python benchmarks/bench_mc.py --ssp out/build-mc/BoostAscent.ssp
echo "== end $(date -u +%H:%M:%S) load $(load)"
