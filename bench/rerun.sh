#!/usr/bin/env bash
# Reruns the measurements of docs/BENCHMARKS.md beyond the report, into bench/results/.
# Needs a release build and, for the peers, `pip install pin ompl onnx onnxruntime safetensors
# numpy toppra`. Takes ~1 h on 2 cores (the five verified rounds dominate).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
fp=target/release/flashplan
out=bench/results
python3 bench/peers/pinocchio_dynamics.py --end-effector catcher --out "$out/robot_catcher.json"
python3 bench/peers/pinocchio_dynamics.py --end-effector hand --out "$out/robot_hand.json"
for ee in hand catcher; do
  "$fp" bench collision --queries data/queries-dev.json --end-effector "$ee" --out "$out/collision_$ee.json"
done
"$fp" bench planners --queries data/queries-dev.json --planners all --time-limit 2 --end-effector hand \
  --out "$out/planners-dev300"
python3 bench/peers/ompl_planners.py --queries data/queries-dev.json --out "$out/planners-ompl" \
  --end-effector hand --limit 100 --time-limit 2 --with-flashplan
python3 bench/peers/onnxruntime.py --queries 2000 --out "$out/network.json"
tmp=$(mktemp -d)
"$fp" plan --planner rrtconnect --queries data/queries-dev.json --simplify --out "$tmp/r.json"
"$fp" timing --results "$tmp/r.json" --method topp --grid 400 --trajectory-out "$tmp/traj.json" --out "$tmp/t.json"
python3 bench/peers/toppra_compare.py --timing "$tmp/t.json" --trajectories "$tmp/traj.json" \
  --gridpoints 401 --out "$out/toppra_rrtc_dev.json"
for seed in 4242 777 31337; do
  "$fp" scenes --count 10000 --seed "$seed" --out "$tmp/fresh$seed.json"
  "$fp" bench verified --queries "$tmp/fresh$seed.json" --rounds 5 --out "$out/verified/fresh10k-seed$seed"
done
"$fp" bench verified --queries data/queries-dev.json --rounds 5 --out "$out/verified/dev"
"$fp" report --out "$out/report"
