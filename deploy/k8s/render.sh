#!/usr/bin/env bash
# Fills the manifests of this folder for one weave in N shards, sized from
# `clothbake plan WEAVE --shards N --json`, and writes them to OUTDIR:
#   render.sh N WEAVE.toml [OUTDIR]        (OUTDIR default: k8s-<weave stem>)
#
# Needs python3 and the clothbake binary here ($CLOTHBAKE, or `clothbake` on PATH) for the
# plan. Environment:
#   IMAGE       the container image with clothbake on PATH (required; see Dockerfile)
#   WEAVE_PATH  the weave file's path inside the volume (default: WEAVE as given, if relative)
#   CLAIM       the PersistentVolumeClaim's name (default clothbake-bake)
#   STORAGE     the claim's size (default 10Gi)
#   CPUS        CPUs of an optics, light or transport pod (default 2, the plan's reference)
#   MEM_EXTRA_MB  MiB added to each pod's memory over the plan's (default 128)
#   ONLY=I      write only light-I.yaml and transport-I.yaml: plain Jobs running shard I
#               alone, to rerun one failed index
# Sizing as for Slurm (../slurm/README.md): memory = 1.25 x plan bytes + MEM_EXTRA_MB MiB,
# activeDeadlineSeconds (per pod) = 2 x plan seconds + 300.
set -euo pipefail

die() { echo "render.sh: $*" >&2; exit 1; }
[[ $# -ge 2 && $1 =~ ^[1-9][0-9]*$ ]] || die "usage: render.sh N WEAVE.toml [OUTDIR]"
n=$1 weave=$2
[[ -f $weave ]] || die "weave file not found: $weave"
[[ -n ${IMAGE:-} ]] || die "set IMAGE to the container image with clothbake (see Dockerfile)"
command -v python3 >/dev/null || die "python3 not found: it reads the plan and fills the templates"
bin=$(command -v "${CLOTHBAKE:-clothbake}") ||
    die "clothbake not found: set CLOTHBAKE or put clothbake on PATH (it plans the bake)"
stem=$(basename "$weave" .toml)
out=${3:-k8s-$stem}
if [[ -z ${WEAVE_PATH:-} ]]; then
    [[ $weave != /* ]] || die "WEAVE is absolute: set WEAVE_PATH to its path inside the volume"
    WEAVE_PATH=$weave
fi
export WEAVE_PATH
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
"$bin" plan "$weave" --shards "$n" --json >"$out/plan.json" || die "clothbake plan failed (see above)"

python3 - "$here" "$out" "$n" "$stem" <<'EOF'
import json, math, os, re, sys
here, out, n, stem = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
env = os.environ
plan = json.load(open(f"{out}/plan.json"))
steps = {s["step"]: s for s in plan["steps"]}
extra = int(env.get("MEM_EXTRA_MB", "128"))
# Object names: lowercase letters, digits and '-', short enough for the pods' names.
name = "clothbake-" + (re.sub(r"[^a-z0-9-]+", "-", stem.lower()).strip("-")[:30] or "weave")
only = env.get("ONLY")
common = {"NAME": name, "STEM": stem, "N": str(n), "WEAVE": env["WEAVE_PATH"],
          "IMAGE": env["IMAGE"], "CLAIM": env.get("CLAIM", "clothbake-bake"),
          "STORAGE": env.get("STORAGE", "10Gi"), "CPU": env.get("CPUS", "2")}

def fill(template, values):
    text = open(f"{here}/{template}").read()
    text = re.sub(r"\$\{([A-Z]+)\}", lambda m: values[m.group(1)], text)
    return text

def write(filename, text):
    with open(f"{out}/{filename}", "w") as f:
        f.write(text)
    print(f"{out}/{filename}")

for template in [] if only else ["pvc.yaml", "toolbox.yaml"]:
    write(template, fill(template, common))
for step in ["optics", "light", "transport", "merge"]:
    s = steps[step]
    values = dict(common, MEM=str(math.ceil(1.25 * s["memory_bytes"] / 2**20) + extra),
                  DEADLINE=str(math.ceil(2 * s["seconds"] + 300)))
    text = fill(f"{step}.yaml", values)
    if only is None:
        write(f"{step}.yaml", text)
        continue
    if step in ("optics", "merge"):
        continue
    # One shard alone: a plain Job of one pod, JOB_COMPLETION_INDEX given by hand.
    i = int(only)
    assert 0 <= i < n, f"ONLY={i} is not a shard of {n}"
    text = text.replace(f"name: {name}-{step}\n", f"name: {name}-{step}-{i}\n", 1)
    text = text.replace(f"  completionMode: Indexed\n  completions: {n}\n  parallelism: {n}\n",
                        "  completions: 1\n  parallelism: 1\n")
    text = text.replace("          env:\n",
                        f'          env:\n            - {{name: JOB_COMPLETION_INDEX, value: "{i}"}}\n')
    write(f"{step}-{i}.yaml", text)
EOF
