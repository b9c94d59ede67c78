#!/usr/bin/env bash
# Reruns the failed tasks of one step of a bake that submit.sh submitted, and the steps
# after it:
#   rerun.sh OUTDIR STEP INDICES        e.g. rerun.sh /shared/bakes/run1 light 5,9
# Since each step waits for every task of the one before (afterok), no task of a later step
# has run yet: their jobs (pending, or cancelled by kill_invalid_depend) are cancelled and
# submitted again whole, each after the one before, the first after the rerun indices.
# The commands come from OUTDIR/jobs.tsv, which is rewritten with the new job ids.
set -euo pipefail

die() { echo "rerun.sh: $*" >&2; exit 1; }
[[ $# == 3 ]] || die "usage: rerun.sh OUTDIR STEP INDICES (as sbatch --array takes them: 5 or 1,5 or 0-3)"
outdir=$1 step=$2 indices=$3
jobs=$outdir/jobs.tsv
[[ -f $jobs ]] || die "$jobs not found: OUTDIR is not one of submit.sh"
grep -q "^$step	" "$jobs" || die "no step '$step' in $jobs (optics, light, transport, merge)"
command -v sbatch >/dev/null || die "sbatch not found"

new=$(mktemp)
dep='' later=''
while IFS=$'\t' read -r s id cmd; do
    if [[ $s == "$step" ]]; then
        # This step: only the indices, after nothing (the step before completed).
        cmd=$(sed -e "s/--array=[^ ]*/--array=$indices/" -e 's/--dependency=[^ ]* //' <<<"$cmd")
        later=1
    elif [[ -n $later ]]; then
        scancel "$id" 2>/dev/null || true
        cmd=$(sed -e "s/--dependency=afterok:[0-9]*/--dependency=afterok:$dep/" <<<"$cmd")
    else
        printf '%s\t%s\t%s\n' "$s" "$id" "$cmd" >>"$new"
        continue
    fi
    id=$(eval "$cmd")
    id=${id%%;*}
    echo "$s: job $id$([[ $s == "$step" ]] && echo ", tasks $indices")"
    printf '%s\t%s\t%s\n' "$s" "$id" "$cmd" >>"$new"
    dep=$id
done <"$jobs"
mv "$new" "$jobs"
