#!/usr/bin/env python3
"""Lists the layers, channels and attributes of a clothrender EXR with the OpenEXR
library's own reader (independent of the Rust `exr` crate that wrote it).

    pip install OpenEXR
    python3 crates/render/examples/list_exr_passes.py out/flat_noon.exr [--check]

With --check, exits 1 unless every pass clothrender writes is present, no light-path,
albedo or alpha value is negative, alpha is in [0, 1], and the attributes are there.
"""

import sys

import numpy as np
import OpenEXR

EXPECTED = (
    ["R", "G", "B", "A", "depth.Z"]
    + [f"{layer}.{c}" for layer in ("L1", "L2", "L3", "other", "albedo") for c in "RGB"]
    + [f"normal.{c}" for c in "XYZ"]
)


def main(path, check):
    problems = []
    with OpenEXR.File(path, separate_channels=True) as f:
        header = f.header()
        channels = f.channels()
        layers = {}
        for name in sorted(channels):
            layer, _, chan = name.rpartition(".")
            layers.setdefault(layer or "(beauty)", []).append(chan)
        for layer, chans in layers.items():
            print(f"{layer}: {', '.join(chans)}")
        for name in sorted(channels):
            px = np.asarray(channels[name].pixels, dtype=np.float64)
            print(f"  {name:10s} {str(channels[name].pixels.dtype):8s} "
                  f"min {px.min():.6g} max {px.max():.6g} mean {px.mean():.6g}")
            if not name.startswith("normal.") and px.min() < 0:
                problems.append(f"{name} has negative values")
            if name == "A" and px.max() > 1:
                problems.append("alpha above 1")
        for key in ("chromaticities", "software", "clothrender:sceneHash"):
            print(f"{key}: {header.get(key)}")
            if key not in header:
                problems.append(f"attribute {key} missing")
        missing = [c for c in EXPECTED if c not in channels]
        if missing:
            problems.append(f"missing channels {missing}")
    if check and problems:
        for p in problems:
            print(f"{path}: {p}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--check"]
    if len(args) != 1:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(main(args[0], "--check" in sys.argv[1:]))
