#!/usr/bin/env bash
# End-to-end test on a real, one-node Slurm on localhost: installs slurm-wlm and munge from
# the Debian packages (if missing), starts munged, slurmctld and slurmd, bakes a weave with
# submit.sh -n N, waits, and compares the merged table with a one-machine bake (cmp).
# Prints PASS and exits 0 only if the tables are identical; prints FAIL and the job logs
# otherwise (exit 1); exits 77 when it cannot run here (not root, the packages cannot be
# installed). Stops the daemons it started, whatever happens.
#
# Run as root on Debian (12 tested), no systemd needed:
#   deploy/slurm/test-local.sh                 # builds the CLI: cargo build --release -p cloth-cli
#   CLOTHBAKE=/path/to/clothbake deploy/slurm/test-local.sh     # uses that binary instead
# Environment: WEAVE (default testdata/weaves/shard_04.toml; several files, separated by
# spaces, are baked as one catalogue and each compared), N (default 4),
# WORK (default /tmp/clothbake-slurm-test, wiped at start), TIMEOUT (seconds, default 3600),
# RERUN=1 (also kill the first optics task while it runs, and finish with rerun.sh).
#
# Everything lives in WORK: slurm.conf (pointed to by SLURM_CONF), its own munge key and
# socket, state, logs. /etc/slurm and a system munged, if any, are left alone.
set -euo pipefail

die() { echo "test-local.sh: $*" >&2; exit 1; }
# Exit code 77 (the automake convention for a skipped test): this machine cannot run it.
skip() { echo "test-local.sh: SKIP: $*" >&2; exit 77; }
[[ $(id -u) == 0 ]] || skip "run as root (it installs packages and starts daemons)"
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
read -ra weaves <<<"${WEAVE:-$repo/testdata/weaves/shard_04.toml}"
n=${N:-4}
work=${WORK:-/tmp/clothbake-slurm-test}
timeout=${TIMEOUT:-3600}
for w in "${weaves[@]}"; do [[ -f $w ]] || die "weave file not found: $w (set WEAVE)"; done

# A previous run killed before its trap could run left its daemons: stop those (their pids
# are in WORK; the name check guards against a pid reused since).
for f in "$work"/*.pid; do
    [[ -f $f ]] || continue
    pid=$(cat "$f")
    [[ $(ps -o comm= -p "$pid" 2>/dev/null) == @(munged|slurmctld|slurmd) ]] && kill "$pid"
    rm -f "$f"
    sleep 1
done

t0=$SECONDS
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null ||
    ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    command -v apt-get >/dev/null || skip "no apt-get to install slurm-wlm and munge"
    export DEBIAN_FRONTEND=noninteractive
    { apt-get update -q && apt-get install -y -q --no-install-recommends slurm-wlm munge; } ||
        skip "slurm-wlm and munge cannot be installed here (apt-get failed)"
fi
install_s=$((SECONDS - t0))
echo "install: ${install_s} s"

t0=$SECONDS
if [[ -z ${CLOTHBAKE:-} ]]; then
    command -v cargo >/dev/null || die "cargo not found: install Rust or set CLOTHBAKE"
    (cd "$repo" && nice -n 10 cargo build --release -p cloth-cli)
    CLOTHBAKE=$repo/target/release/clothbake
fi
[[ -x $CLOTHBAKE ]] || die "CLOTHBAKE is not an executable: $CLOTHBAKE"
CLOTHBAKE=$(realpath "$CLOTHBAKE")
export CLOTHBAKE
echo "build: $((SECONDS - t0)) s ($CLOTHBAKE)"

rm -rf "$work"
mkdir -p "$work"/{munge,state,spool,out}
chmod 755 "$work" "$work/munge" # munged insists that its socket's directory be searchable

host=$(hostname -s)
# Leave the system 1 GiB: slurmd refuses a node that claims more memory than it has.
mem=$(awk '/^MemTotal:/ { print int($2 / 1024) - 1024 }' /proc/meminfo)
cat >"$work/slurm.conf" <<EOF
ClusterName=clothbake-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$work/munge/munge.socket
MpiDefault=none
MailProg=/bin/true
# No cgroups in a container without systemd: track processes by parent pid.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
# Without cgroups, memory limits are enforced by polling each task's memory every second:
# a task larger than its --mem is killed, as on a cluster, so too small a --mem fails here.
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=task=1
JobAcctGatherParams=OverMemoryKill
AccountingStorageType=accounting_storage/none
# A failed task cancels the steps after it instead of leaving them pending for ever.
DependencyParameters=kill_invalid_depend
# Keep finished jobs visible to scontrol for the checks below.
MinJobAge=3600
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.daemon-pid
SlurmdPidFile=$work/slurmd.daemon-pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host CPUs=$(nproc) RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf

# Stops the daemons this script started: slurmd and slurmctld first, munged (which they
# talk to while shutting down) last; kill -9 what has not stopped after 10 s.
# shellcheck disable=SC2317 # called by the trap
stop() {
    local name pid
    for name in slurmd slurmctld munged; do
        [[ -f $work/$name.pid ]] || continue
        pid=$(cat "$work/$name.pid")
        kill "$pid" 2>/dev/null || true
        for _ in $(seq 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
        if kill -0 "$pid" 2>/dev/null; then kill -9 "$pid" || true; fi
        rm -f "$work/$name.pid"
    done
}
trap stop EXIT

# Daemons in the foreground (-F, -D), in the background of this script: no systemd needed,
# and $! is the pid to stop. Our own munge key and socket, so a system munged is untouched.
mungekey --create --keyfile="$work/munge/munge.key"
munged -F --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
    --seed-file="$work/munge/munged.seed" >"$work/munged.out" 2>&1 &
echo $! >"$work/munged.pid"
for _ in $(seq 20); do [[ -S $work/munge/munge.socket ]] && break; sleep 0.5; done
[[ -S $work/munge/munge.socket ]] || { cat "$work/munged.out"; die "munged did not start"; }
slurmctld -D -i >"$work/slurmctld.out" 2>&1 &
echo $! >"$work/slurmctld.pid"
# The jobs inherit slurmd's niceness: this machine may be shared.
nice -n 10 slurmd -D >"$work/slurmd.out" 2>&1 &
echo $! >"$work/slurmd.pid"
for _ in $(seq 60); do
    [[ $(sinfo -h -o %T 2>/dev/null) == idle ]] && break
    sleep 1
done
[[ $(sinfo -h -o %T 2>/dev/null) == idle ]] ||
    { tail -n 20 "$work"/slurm*.out; die "the node did not come up idle"; }
echo "slurm: node $host idle ($(nproc) CPUs, ${mem} MiB)"

t0=$SECONDS
"$here/submit.sh" -n "$n" -o "$work/out" "${weaves[@]}"
ids=$(cut -f2 "$work/out/jobs.tsv" | paste -sd,)
wait_jobs() {
    while [[ -n $(squeue -h -j "$ids" 2>/dev/null) ]]; do
        ((SECONDS - t0 < timeout)) || { squeue; break; }
        sleep 2
    done
}
if [[ -n ${RERUN:-} ]]; then
    # Kill the first optics task while it runs: it must leave no part, the later steps are
    # cancelled, and rerun.sh of that one index must complete the bake.
    optics=$(cut -f2 "$work/out/jobs.tsv" | head -n 1)
    until [[ $(squeue -h -j "${optics}_0" -o %T 2>/dev/null) == RUNNING ]]; do sleep 0.5; done
    sleep 3
    scancel "${optics}_0"
    wait_jobs
    part=$work/out/parts/$(basename "${weaves[0]}" .toml)/optics.part
    [[ ! -e $part ]] || die "the killed optics task left $part"
    echo "rerun: killed task ${optics}_0 left no part; rerunning it"
    "$here/rerun.sh" "$work/out" optics 0
    ids=$(cut -f2 "$work/out/jobs.tsv" | paste -sd,)
fi
wait_jobs
run_s=$((SECONDS - t0))
echo "slurm run (submit to merged table): ${run_s} s"

# Every task of every array must have completed (one line per task).
jobstates() {
    local id
    for id in ${ids//,/ }; do scontrol -o show job "$id"; done |
        grep -o 'JobId=[0-9]* ArrayJobId=[0-9]* ArrayTaskId=[0-9]*\|JobName=[^ ]*\|JobState=[A-Z_]*\|ExitCode=[0-9:]*' |
        paste -d' ' - - - -
}
states=$(jobstates)
bad=$(grep -vc 'JobState=COMPLETED' <<<"$states" || true)
echo "array tasks: $(wc -l <<<"$states"), not completed: $bad"

# Each merged table against its one-machine bake.
same=0
if [[ $bad == 0 ]]; then
    for w in "${weaves[@]}"; do
        stem=$(basename "$w" .toml)
        t0=$SECONDS
        nice -n 10 "$CLOTHBAKE" "$w" -q -o "$work/$stem.one-machine.ctab"
        echo "one-machine bake of $stem: $((SECONDS - t0)) s"
        cmp "$work/out/$stem.ctab" "$work/$stem.one-machine.ctab" && same=$((same + 1))
    done
fi
if [[ $same == "${#weaves[@]}" ]]; then
    echo "PASS: ${#weaves[@]} merged table(s) byte-identical to the one-machine bake (N=$n; install ${install_s} s, run ${run_s} s)"
    exit 0
fi
echo "FAIL: the sharded table differs from the one-machine bake or a job did not complete"
echo "$states"
for f in "$work"/out/logs/*; do
    echo "=== $f"
    cat "$f"
done
echo "=== slurmctld.log (last 30 lines)"
tail -n 30 "$work/slurmctld.log" || true
exit 1
