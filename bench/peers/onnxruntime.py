#!/usr/bin/env python3
"""onnxruntime on the SAME weights and inputs as FlashPlan's hot path, 1 thread, same run.

Builds an ONNX graph of the FlashPlan network (Conv + BatchNormalization + Relu blocks, residual
Add, AveragePool for the adaptive pooling, Gemm layers, the straight-line skip of the q head)
from a model directory's config.json + model.safetensors with the Python `onnx` helper, checks
onnxruntime's outputs against the hot path's (dumped by `flashplan bench network --dump`), and
times onnxruntime at batch 1 on one thread. Then runs `flashplan bench network` on the same
queries in the same run, and writes both to one JSON.

    pip install onnx onnxruntime safetensors numpy
    cargo build --release
    python3 bench/peers/onnxruntime.py [--model models/default] [--queries 2000] [--out bench/results/network.json]
"""
import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# This file shares its name with the package: keep its own folder off the import path.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from safetensors.numpy import load_file

ROOT = Path(__file__).resolve().parents[2]


def build_graph(cfg, w):
    """ONNX graph of the network in eval mode (BatchNorm with running statistics)."""
    nodes, inits = [], []

    def const(name, array):
        inits.append(numpy_helper.from_array(np.asarray(array, dtype=np.float32), name))
        return name

    def conv_block(x, prefix, stride):
        out = f"{prefix}.out"
        nodes.append(helper.make_node("Conv", [x, const(f"{prefix}.w", w[f"{prefix}.conv.weight"]),
                                              const(f"{prefix}.b", w[f"{prefix}.conv.bias"])],
                                      [f"{prefix}.c"], kernel_shape=[3, 3], pads=[1, 1, 1, 1],
                                      strides=[stride, stride]))
        nodes.append(helper.make_node("BatchNormalization",
                                      [f"{prefix}.c", const(f"{prefix}.g", w[f"{prefix}.bn.gamma"]),
                                       const(f"{prefix}.be", w[f"{prefix}.bn.beta"]),
                                       const(f"{prefix}.m", w[f"{prefix}.bn.running_mean"]),
                                       const(f"{prefix}.v", w[f"{prefix}.bn.running_var"])],
                                      [f"{prefix}.n"], epsilon=1e-5))
        nodes.append(helper.make_node("Relu", [f"{prefix}.n"], [out]))
        return out

    x = conv_block("context", "context_stem", 1)
    for b in range(cfg["residual_blocks"]):
        y = conv_block(x, f"residual.{b}.first", 1)
        y = conv_block(y, f"residual.{b}.second", 1)
        nodes.append(helper.make_node("Add", [x, y], [f"res{b}"]))
        x = f"res{b}"
    nodes.append(helper.make_node("Flatten", [x], ["ctx_flat"], axis=1))
    m = "grid"
    for b in range(len(cfg["map_channels"])):
        m = conv_block(m, f"map.{b}", 2)
    side = cfg["grid"]
    for _ in cfg["map_channels"]:
        side = (side + 1) // 2
    k = side // cfg["map_pool"]
    assert k * cfg["map_pool"] == side, "adaptive pooling exported as AveragePool needs a divisible size"
    nodes.append(helper.make_node("AveragePool", [m], ["pooled"], kernel_shape=[k, k], strides=[k, k]))
    nodes.append(helper.make_node("Flatten", ["pooled"], ["map_flat"], axis=1))
    nodes.append(helper.make_node("Concat", ["ctx_flat", "map_flat"], ["h0"], axis=1))
    h = "h0"
    for l in range(len(cfg["mlp_hidden"])):
        nodes.append(helper.make_node("Gemm", [h, const(f"mlp{l}.w", w[f"mlp.{l}.weight"]),
                                               const(f"mlp{l}.b", w[f"mlp.{l}.bias"])], [f"mlp{l}.z"]))
        nodes.append(helper.make_node("Relu", [f"mlp{l}.z"], [f"h{l + 1}"]))
        h = f"h{l + 1}"
    n, dof = cfg["n_points"], cfg["context_cols"]
    k_hyp = cfg.get("hypotheses", 1)
    heads = ["head_feasibility", "head_s", "head_q"] + [h for h in ["head_choice", "head_detour"] if f"{h}.weight" in w]
    for head in heads:
        src = h
        if head == "head_detour" and "head_detour_hidden.weight" in w:
            # The detour head's own hidden layer (config `detour_hidden`).
            nodes.append(helper.make_node("Gemm", [h, const("detour_hidden.w", w["head_detour_hidden.weight"]),
                                                   const("detour_hidden.b", w["head_detour_hidden.bias"])],
                                          ["detour_hidden.z"]))
            pre = "detour_hidden.z"
            if "head_detour_probe.weight" in w:
                # The detour probe (config `detour_probe`) enters the hidden layer through its own weights.
                nodes.append(helper.make_node("MatMul", ["probe", const("detour_probe.w", w["head_detour_probe.weight"])],
                                              ["detour_probe.z"]))
                nodes.append(helper.make_node("Add", [pre, "detour_probe.z"], ["detour_hidden.zp"]))
                pre = "detour_hidden.zp"
            nodes.append(helper.make_node("Relu", [pre], ["detour_hidden"]))
            src = "detour_hidden"
        nodes.append(helper.make_node("Gemm", [src, const(f"{head}.w", w[f"{head}.weight"]),
                                               const(f"{head}.b", w[f"{head}.bias"])], [f"{head}.z"]))
    nodes.append(helper.make_node("Identity", ["head_feasibility.z"], ["logit"]))
    nodes.append(helper.make_node("Sigmoid", ["head_s.z"], ["s"]))
    # q = line(q_init -> q_goal) + delta, with q_init/q_goal rows 0 and 1 of the context.
    nodes.append(helper.make_node("Flatten", ["context"], ["ctx_in"], axis=1))
    frac = np.array([i / (n - 1) for i in range(n)], dtype=np.float32)
    # line_flat[i*dof + j] = ctx[j] + (ctx[dof + j] - ctx[j]) * frac[i]  as one MatMul.
    a = np.zeros((cfg["context_rows"] * dof, n * dof), dtype=np.float32)
    for i in range(n):
        for j in range(dof):
            a[j, i * dof + j] = 1.0 - frac[i]
            a[dof + j, i * dof + j] = frac[i]
    # Every hypothesis is an offset from the same line.
    nodes.append(helper.make_node("MatMul", ["ctx_in", const("line_map", np.tile(a, (1, k_hyp)))], ["line"]))
    nodes.append(helper.make_node("Add", ["line", "head_q.z"], ["q_flat"]))
    nodes.append(helper.make_node("Reshape", ["q_flat", const_i64(inits, "q_shape", [-1, k_hyp, n, dof])], ["q"]))
    outputs = [helper.make_tensor_value_info("logit", TensorProto.FLOAT, [1, 1]),
               helper.make_tensor_value_info("s", TensorProto.FLOAT, [1, n]),
               helper.make_tensor_value_info("q", TensorProto.FLOAT, [1, k_hyp, n, dof])]
    if "head_choice" in heads:
        nodes.append(helper.make_node("Identity", ["head_choice.z"], ["choice"]))
        outputs.append(helper.make_tensor_value_info("choice", TensorProto.FLOAT, [1, w["head_choice.bias"].shape[0]]))
    if "head_detour" in heads:
        nodes.append(helper.make_node("Identity", ["head_detour.z"], ["detour"]))
        outputs.append(helper.make_tensor_value_info("detour", TensorProto.FLOAT, [1, w["head_detour.bias"].shape[0]]))
    inputs = [helper.make_tensor_value_info("context", TensorProto.FLOAT, [1, 1, cfg["context_rows"], dof]),
              # The occupancy grid, then the two straight-line channels when the model has them.
              helper.make_tensor_value_info("grid", TensorProto.FLOAT,
                                            [1, 3 if cfg.get("line_channels") else 1, cfg["grid"], cfg["grid"]])]
    if "head_detour_probe.weight" in w:
        inputs.append(helper.make_tensor_value_info("probe", TensorProto.FLOAT,
                                                    [1, w["head_detour_probe.weight"].shape[0]]))
    graph = helper.make_graph(
        nodes, "flashplan",
        inputs,
        outputs,
        initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    return model


def const_i64(inits, name, values):
    inits.append(numpy_helper.from_array(np.asarray(values, dtype=np.int64), name))
    return name


def summarize(us):
    v = np.sort(np.asarray(us))
    q = lambda p: float(v[int(round((len(v) - 1) * p))])
    return {"median_us": q(0.5), "p90_us": q(0.9), "p99_us": q(0.99), "max_us": q(1.0),
            "p99_over_median": q(0.99) / q(0.5), "samples": len(v)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=str(ROOT / "models/default"))
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--flashplan", default=str(ROOT / "target/release/flashplan"))
    ap.add_argument("--out", default=str(ROOT / "bench/results/network.json"))
    args = ap.parse_args()

    cfg = json.loads(Path(args.model, "config.json").read_text())["network"]
    w = load_file(str(Path(args.model, "model.safetensors")))
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp, "inputs.safetensors")
        ours_json = Path(tmp, "flashplan.json")
        model_arg = [] if Path(args.model).resolve() == (ROOT / "models/default").resolve() else ["--model", args.model]
        subprocess.run([args.flashplan, "bench", "network", "--queries", str(args.queries), "--seed", str(args.seed),
                        "--dump", str(dump), "--out", str(ours_json)] + model_arg, check=True)
        ours = json.loads(ours_json.read_text())
        data = load_file(str(dump))

    # The session is made after FlashPlan's run, so nothing of onnxruntime's is alive during it.
    session_options = ort.SessionOptions()
    session_options.intra_op_num_threads = 1
    session_options.inter_op_num_threads = 1
    session_options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    sess = ort.InferenceSession(build_graph(cfg, w).SerializeToString(), session_options,
                                providers=["CPUExecutionProvider"])

    input_names = [i.name for i in sess.get_inputs()]  # context, grid and, with the detour probe, probe
    feed = lambda k: {name: data[name][k:k + 1] for name in input_names}
    # Same outputs on the same inputs.
    worst = 0.0
    for k in range(min(200, len(data["context"]))):
        outputs = sess.run(None, feed(k))
        names = [o.name for o in sess.get_outputs()]
        for name, value in zip(names, outputs):
            worst = max(worst, float(np.abs(value - data[name][k]).max()))
    # Batch-1 latency, one thread: a warm-up pass, then one timed call per query.
    feeds = [feed(k) for k in range(len(data["context"]))]
    for f in feeds[:100]:
        sess.run(None, f)
    times = []
    for f in feeds:
        t = time.perf_counter()
        sess.run(None, f)
        times.append((time.perf_counter() - t) * 1e6)
    peer = summarize(times)
    result = {
        "onnxruntime": {"version": ort.__version__, "threads": 1, "forward_batch1": peer,
                        "max_abs_difference_to_hot_path": worst},
        "flashplan": ours,
        "ratio_hot_forward_over_onnxruntime_median": ours["shipped"]["forward_only"]["median_us"] / peer["median_us"],
        "ratio_hot_planner_over_onnxruntime_median": ours["shipped"]["planner_latency"]["median_us"] / peer["median_us"],
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"onnxruntime {ort.__version__} (1 thread): median {peer['median_us']:.1f} us, p99 {peer['p99_us']:.1f}, "
          f"max {peer['max_us']:.1f}; outputs within {worst:.2e} of the hot path")
    sh = ours["shipped"]
    print(f"flashplan hot path: forward median {sh['forward_only']['median_us']:.1f} us, whole planner median "
          f"{sh['planner_latency']['median_us']:.1f} us (p99 {sh['planner_latency']['p99_us']:.1f}); "
          f"ratio forward/onnxruntime {result['ratio_hot_forward_over_onnxruntime_median']:.2f}")
    if worst > 1e-3:
        print("ERROR: onnxruntime and the hot path disagree", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
