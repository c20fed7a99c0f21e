#!/usr/bin/env python3
"""Dev-only: run the four MediaPipe models with Google's LiteRT on fixed synthetic inputs and store
the outputs as little-endian f32 files, the reference the tract backend is tested against.

Usage: python scripts/dev/litert_reference_outputs.py MODEL_DIR OUT_DIR   (needs ai-edge-litert, numpy)
Input pattern (must match crates/hands/tests/backend.rs): value[i] = ((i * 7919) % 256) / 255.
"""
import sys, os, json
import numpy as np
from ai_edge_litert.interpreter import Interpreter

model_dir, out_dir = sys.argv[1], sys.argv[2]
os.makedirs(out_dir, exist_ok=True)
meta = {}
for name in ["palm_detection_full", "palm_detection_lite", "hand_landmark_full", "hand_landmark_lite"]:
    it = Interpreter(model_path=f"{model_dir}/{name}.tflite", num_threads=1)
    it.allocate_tensors()
    inp = it.get_input_details()[0]
    n = int(np.prod(inp["shape"]))
    x = ((np.arange(n, dtype=np.int64) * 7919) % 256).astype(np.float32) / 255.0
    it.set_tensor(inp["index"], x.reshape(inp["shape"]))
    it.invoke()
    outs = []
    for k, o in enumerate(it.get_output_details()):
        v = it.get_tensor(o["index"]).astype("<f4").ravel()
        v.tofile(f"{out_dir}/{name}.out{k}.f32")
        outs.append({"name": o["name"], "shape": [int(d) for d in o["shape"]]})
    meta[name] = {"input": [int(d) for d in inp["shape"]], "outputs": outs}
json.dump(meta, open(f"{out_dir}/meta.json", "w"), indent=1)
print(json.dumps(meta, indent=1))
