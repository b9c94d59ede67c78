"""BSDF evaluations and samples per second through the plugin's batch calls (numpy lanes
in, one call into Rust), near and far, on TABLE:

    python tests/throughput.py TABLE [LANES]
"""

import json
import sys
import time

import numpy as np

import woven._woven as native


def main(table, lanes=200_000):
    cloth = native.Cloth(table, (40.0, 40.0), 0.0)
    rng = np.random.default_rng(1)
    uv = rng.random((lanes, 2), dtype=np.float32)
    wi = rng.normal(size=(lanes, 3)).astype(np.float32)
    wi[:, 2] = np.abs(wi[:, 2]) + 0.1
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo = rng.normal(size=(lanes, 3)).astype(np.float32)
    wo[:, 2] = np.abs(wo[:, 2])
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    u = rng.random((lanes, 2), dtype=np.float32)
    out = {}
    for model, avg in [("yarn", 0.0), ("average", 1.0)]:
        a = np.full(lanes, avg, np.float32).tobytes()
        cloth.eval(uv[:1000].tobytes(), wi[:1000].tobytes(), wo[:1000].tobytes(), a[:4000])
        t0 = time.perf_counter()
        cloth.eval(uv.tobytes(), wi.tobytes(), wo.tobytes(), a)
        t1 = time.perf_counter()
        cloth.sample(uv.tobytes(), wi.tobytes(), u.tobytes(), a)
        t2 = time.perf_counter()
        out[model] = {"eval_per_s": lanes / (t1 - t0), "sample_per_s": lanes / (t2 - t1)}
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 200_000)
