#!/usr/bin/env bash
# Submits a sharded bake of one or more weave files as four Slurm job arrays:
#   optics (one task per weave) -> light (W*N) -> transport (W*N) -> merge (one per weave),
# each after the one before (--dependency=afterok), sized from `clothbake plan --json`.
#
# Usage: submit.sh -n N -o OUTDIR WEAVE.toml [WEAVE.toml ...]
#
# Needs on the submit host: sbatch (Slurm client), python3 (reads the plan's JSON) and the
# clothbake binary: $CLOTHBAKE, or `clothbake` on PATH. The binary, the weave files and
# OUTDIR must be at the same paths on the compute nodes (a shared filesystem).
# Sizing (README.md, "Sizing"): --time = 2 x plan seconds + 5 min; --mem = 1.25 x plan
# bytes + $MEM_EXTRA_MB (default 128) MiB, rounded up; --cpus-per-task = $CPUS (default 2,
# the plan's reference machine; merge gets 1).
# Other sbatch options come from sbatch's own environment variables
# (SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_QOS, ...).
set -euo pipefail

die() { echo "submit.sh: $*" >&2; exit 1; }
usage() { die "usage: submit.sh -n N -o OUTDIR WEAVE.toml [WEAVE.toml ...]"; }

n='' outdir=''
while getopts "n:o:h" opt; do
    case $opt in
        n) n=$OPTARG ;;
        o) outdir=$OPTARG ;;
        *) usage ;;
    esac
done
shift $((OPTIND - 1))
[[ $n =~ ^[1-9][0-9]*$ ]] || usage
[[ -n $outdir && $# -ge 1 ]] || usage

command -v sbatch >/dev/null || die "sbatch not found: install the Slurm client (Debian: slurm-client)"
command -v python3 >/dev/null || die "python3 not found: it reads the plan's JSON"
bin=$(command -v "${CLOTHBAKE:-clothbake}") ||
    die "clothbake not found: set CLOTHBAKE or put clothbake on PATH"
bin=$(realpath "$bin")
here=$(cd "$(dirname "$0")" && pwd)
cpus=${CPUS:-2}
extra=${MEM_EXTRA_MB:-128}
[[ $cpus =~ ^[1-9][0-9]*$ && $extra =~ ^[0-9]+$ ]] || die "CPUS and MEM_EXTRA_MB must be whole numbers"

# Absolute paths: the jobs may start in another directory. One stem per weave, since the
# parts and the table are named after it.
weaves=()
for w in "$@"; do
    [[ -f $w ]] || die "weave file not found: $w"
    weaves+=("$(realpath "$w")")
done
dups=$(for w in "${weaves[@]}"; do basename "$w" .toml; done | sort | uniq -d)
[[ -z $dups ]] || die "two weave files share the stem '$dups' (parts and tables are named after it)"

mkdir -p "$outdir/logs"
outdir=$(realpath "$outdir")
printf '%s\n' "${weaves[@]}" >"$outdir/weaves.txt"
for w in "${weaves[@]}"; do mkdir -p "$outdir/parts/$(basename "$w" .toml)"; done

"$bin" plan "${weaves[@]}" --shards "$n" --json >"$outdir/plan.json" ||
    die "clothbake plan failed (see above)"

# One line per step: "step minutes mebibytes", the per-step maximum over every weave.
sizes=$(python3 - "$outdir/plan.json" "$n" "${#weaves[@]}" "$extra" <<'EOF'
import json, math, sys
plan = json.load(open(sys.argv[1]))
n, w, extra = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
if plan["shards"] != n or len(plan["weaves"]) != w:
    sys.exit(f"plan.json: {plan['shards']} shards of {len(plan['weaves'])} weaves, expected {n} of {w}")
for s in plan["steps"]:
    minutes = math.ceil((2 * s["seconds"] + 300) / 60)
    mib = math.ceil(1.25 * s["memory_bytes"] / 2**20) + extra
    print(s["step"], minutes, mib)
EOF
)

jobs=$outdir/jobs.tsv
: >"$jobs"
dep=
wn=${#weaves[@]}
for step in optics light transport merge; do
    read -r _ minutes mib < <(grep "^$step " <<<"$sizes") || die "plan.json has no step '$step'"
    case $step in
        optics | merge) tasks=$wn ;;
        *) tasks=$((wn * n)) ;;
    esac
    c=$cpus
    [[ $step == merge ]] && c=1
    args=(--parsable --job-name="clothbake-$step" --array="0-$((tasks - 1))"
        --time="$minutes" --mem="${mib}M" --cpus-per-task="$c" --nodes=1 --ntasks=1
        --output="$outdir/logs/$step-%A_%a.out" --export="ALL,CLOTHBAKE=$bin"
        ${dep:+--dependency=afterok:$dep})
    id=$(sbatch "${args[@]}" "$here/step.sbatch" "$step" "$n" "$outdir")
    id=${id%%;*} # --parsable prints "id;cluster" on multi-cluster setups
    # The exact command, for resubmitting one index: replace --array=... with --array=I.
    printf '%s\t%s\t%s\n' "$step" "$id" "$(printf '%q ' sbatch "${args[@]}" "$here/step.sbatch" "$step" "$n" "$outdir")" >>"$jobs"
    echo "$step: job $id, $tasks task(s), --time=${minutes} --mem=${mib}M --cpus-per-task=$c"
    dep=$id
done
echo "tables: $outdir/<weave stem>.ctab; logs: $outdir/logs; job ids: $jobs"
