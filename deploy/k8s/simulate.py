#!/usr/bin/env python3
"""Runs the commands of rendered manifests here, without Kubernetes: a check of the pods'
shell scripts, paths and indexes, not of Kubernetes itself.

    python3 deploy/k8s/simulate.py DIR VOLUME [MANIFEST.yaml ...]

DIR holds render.sh's output; VOLUME is a directory standing for the shared volume (it
must hold the weave files at their WEAVE_PATH). Runs the manifests named (default
optics.yaml, light.yaml, transport.yaml and merge.yaml) in that order, each Job's pods
one after the other, with
the container's env and JOB_COMPLETION_INDEX set as Kubernetes sets it, /bake read as
VOLUME and `clothbake` taken from PATH. Stops at the first pod that fails. Needs PyYAML.
"""
import os
import subprocess
import sys

import yaml

manifests, volume = sys.argv[1], os.path.abspath(sys.argv[2])
names = sys.argv[3:] or ["optics.yaml", "light.yaml", "transport.yaml", "merge.yaml"]
for name in names:
    job = yaml.safe_load(open(os.path.join(manifests, name)))
    spec = job["spec"]
    container = spec["template"]["spec"]["containers"][0]
    indexed = spec.get("completionMode") == "Indexed"
    for index in range(spec.get("completions", 1)):
        env = dict(os.environ)
        env.update({e["name"]: e["value"].replace("/bake", volume, 1) for e in container["env"]})
        if indexed:
            env["JOB_COMPLETION_INDEX"] = str(index)
        command = container["command"] + [a.replace("/bake", volume) for a in container["args"]]
        print(f"{job['metadata']['name']} pod {index}", flush=True)
        done = subprocess.run(command, env=env)
        if done.returncode != 0:
            sys.exit(f"{job['metadata']['name']} pod {index}: exit {done.returncode}")
