#!/usr/bin/env bash
# One array task of a sharded bake; submit.sh submits it once per step:
#   sbatch --array=0-(TASKS-1) ... step.sbatch STEP N OUTDIR
# STEP is optics, light, transport or merge; OUTDIR holds weaves.txt (one weave file a
# line, absolute). optics and merge: task t is weave t. light and transport: task t is
# weave t / N, shard t % N. Parts go to OUTDIR/parts/<stem>/, the table to OUTDIR/<stem>.ctab.
# clothbake writes every part atomically, so a failed task leaves nothing the next step
# accepts and rerunning only its index completes the set.
set -euo pipefail

step=$1 n=$2 outdir=$3
t=${SLURM_ARRAY_TASK_ID:?step.sbatch runs as a Slurm array task (sbatch --array)}
bin=${CLOTHBAKE:-clothbake}
# Rayon would otherwise use every core of the node, not the ones Slurm gave the task.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

case $step in
    optics | merge) w=$t ;;
    light | transport) w=$((t / n)) i=$((t % n)) ;;
    *) echo "step.sbatch: unknown step '$step'" >&2; exit 2 ;;
esac
weave=$(sed -n "$((w + 1))p" "$outdir/weaves.txt")
[[ -n $weave ]] || { echo "step.sbatch: no weave $w in $outdir/weaves.txt" >&2; exit 2; }
parts=$outdir/parts/$(basename "$weave" .toml)
# Every part named, not globbed: a missing one is then an error naming it.
lights=() transports=()
for ((k = 0; k < n; k++)); do
    lights+=("$parts/light.$k.part")
    transports+=("$parts/transport.$k.part")
done

echo "$step task $t: $weave${i+ shard $i/$n} on $(hostname), $RAYON_NUM_THREADS thread(s)"
case $step in
    optics) cmd=("$bin" "$weave" --step optics -o "$parts/optics.part") ;;
    light) cmd=("$bin" "$weave" --step light --shard "$i/$n" --with "$parts/optics.part"
        -o "$parts/light.$i.part") ;;
    transport) cmd=("$bin" "$weave" --step transport --shard "$i/$n"
        --with "$parts/optics.part" "${lights[@]}" -o "$parts/transport.$i.part") ;;
    merge) cmd=("$bin" merge "$parts/optics.part" "${transports[@]}"
        -o "$outdir/$(basename "$weave" .toml).ctab") ;;
esac
echo "+ ${cmd[*]}"
# The task's wall and CPU time, in the log: the plan's estimates can be checked against it.
TIMEFORMAT="$step task $t: %R s wall, %U s user, %S s system"
time "${cmd[@]}"
