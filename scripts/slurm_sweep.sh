#!/bin/bash
# slurm_sweep.sh: a vesica parameter sweep as a SLURM job array, one point per task.
#
# From the repository root, with the release binary built (./scripts/setup.sh):
#
#   bash scripts/slurm_sweep.sh submit     # sizes the array with `vesica sweep --count`,
#                                          # submits it, and a summary job that waits for it
#   sbatch scripts/slurm_sweep.sh          # or only the array, sized by --array below
#
# Settings (environment variables, also passed on to the jobs):
#   SWEEP       the sweep file        (default runs/fig6_sweep.toml)
#   OUT         the output directory  (default fig6_sweep, relative to the submit directory)
#   VESICA      the binary            (default: `vesica` on the PATH, else
#               ./target/release/vesica; `submit` passes its absolute path to the jobs)
#   JOBS        points run at once by the summary job if it has points left (default 1)
#   CPUS        cores per task        (default: the sweep's own estimate, the most
#               replicas of a point: `vesica sweep SWEEP -o OUT --estimate`)
#   MEM_MB      memory per task, MiB  (default: the estimate's memory_mib, the largest
#               point's; the summary job asks JOBS times CPUS and MEM_MB)
#   MAX_HOURS   wall-time limit of a point in this allocation, `--max-hours` of vesica
#               (default: derived from the job's time limit, `squeue -o %L`: the time
#               left minus WARN_SECONDS, at least half the time left)
#   WARN_SECONDS  lead of SLURM's warning, as in --signal=B:USR1@300 below (default 300)
#   MAX_RESTARTS  how often one task may requeue itself (default 20)
#   e.g.  SWEEP=my_sweep.toml OUT=my_sweep bash scripts/slurm_sweep.sh submit --time=12:00:00
#   (`submit` passes its further arguments on to both sbatch calls)
#
# Sizing the array: one task per point, --array=0-(N-1). `submit` asks vesica itself:
# `vesica sweep SWEEP -o OUT --estimate` prints `points=N threads=T memory_mib=M`, the
# same count (and the same validation of the sweep file) that the tasks will use. With
# plain sbatch, override the line below:
# sbatch --array=0-$(( $(vesica sweep SWEEP -o OUT --count) - 1 )) ...;
# a trailing %K (--array=0-23%4) runs at most K tasks at a time. An index past the end
# fails at once (exit 2); too small an array leaves points for the summary job.
#
# Each task runs `vesica sweep SWEEP -o OUT --task-index $SLURM_ARRAY_TASK_ID`: it
# validates every point of the sweep, then runs only its own point into
# OUT/point_<i>.h5 (skipped if already complete, resumed if it has a checkpoint). The
# task that completes the last point also writes OUT/summary.csv and OUT/summary.h5.
# The summary job (`submit`, afterany) then runs `vesica sweep SWEEP -o OUT` without a
# task index: it runs or resumes whatever a task left incomplete and (re)writes the
# summary.
#
# Points longer than the time limit use vesica's long-run controls, `--max-hours H`
# (checkpoint and stop, exit code 3) and SIGUSR1 (checkpoint and go on):
#   - Every task passes `--max-hours $MAX_HOURS` to vesica, MAX_HOURS derived from the
#     time its allocation has left (`squeue -h -j ${SLURM_ARRAY_JOB_ID}_$SLURM_ARRAY_TASK_ID
#     -o %L`) minus
#     WARN_SECONDS: vesica checkpoints and stops by itself before the limit, with exit
#     code 3, and the task requeues itself.
#   - `#SBATCH --signal=B:USR1@300`: five minutes before the limit SLURM sends SIGUSR1 to
#     this script, which passes it on to vesica: vesica writes a checkpoint at its next
#     block boundary and goes on (the result stays bitwise that of an uninterrupted
#     run). A task running `vesica sweep` then requeues itself: SLURM stops it
#     (SIGTERM: vesica checkpoints again and exits 130) and starts it again later.
#   - A task whose point has a checkpoint (an earlier run of the task was stopped)
#     continues it with `vesica resume OUT/point_<i>.h5 --max-hours $MAX_HOURS`; exit 0
#     when the point is complete.
#   The requeues need `--requeue` (below) and stop after MAX_RESTARTS; the summary job
#   continues whatever is left. Without SLURM's warning (another --signal, or none), a
#   task stopped by its time limit still gets SIGTERM first: vesica checkpoints and
#   exits 130, and the summary job (or resubmitting the array) continues the point.
#   SLURM delays a requeued task by about two minutes (its BeginTime) before it runs
#   again.
#
# Resources: a point runs its replicas on the task's cores (annealing has one; a
# tempering scene runs sampler.replicas at once), and vesica runs with
# --threads $SLURM_CPUS_PER_TASK (without task binding a process would see every core
# of the node). `submit` asks vesica for the sweep's estimate (the most replicas of a
# point and the largest point's memory need) and requests them with --cpus-per-task and
# --mem; the #SBATCH lines below are what a plain `sbatch` uses. The time limit is per
# point: runs/critical_angle.toml takes ~26 s per 100 000 sweeps here.
#
#SBATCH --job-name=vesica-sweep
#SBATCH --array=0-8
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=01:00:00
#SBATCH --signal=B:USR1@300
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=slurm-%x-%A_%a.out

set -euo pipefail

SWEEP=${SWEEP:-runs/fig6_sweep.toml}
OUT=${OUT:-fig6_sweep}
if [[ -z "${VESICA:-}" ]]; then
    VESICA=$(command -v vesica || echo ./target/release/vesica)
fi
JOBS=${JOBS:-1}
WARN_SECONDS=${WARN_SECONDS:-300}
MAX_RESTARTS=${MAX_RESTARTS:-20}
export SWEEP OUT VESICA JOBS WARN_SECONDS MAX_RESTARTS

# Exit codes of vesica (docs/format.md, "Exit codes").
EXIT_TIME_LIMIT=3
EXIT_INTERRUPTED=130

if [[ "${1:-}" == submit ]]; then
    shift
    [[ -x "$VESICA" ]] || { echo "slurm_sweep.sh: no binary $VESICA (run ./scripts/setup.sh, or set VESICA)" >&2; exit 2; }
    VESICA=$(realpath "$VESICA")
    # vesica validates the sweep file and prints its number of points and what the most
    # demanding point needs (exit 2, with the reason on stderr, if the file is bad):
    # points=N threads=T memory_mib=M.
    est=$("$VESICA" sweep "$SWEEP" -o "$OUT" --estimate)
    n='' threads='' mem=''
    for kv in $est; do
        case $kv in
            points=*) n=${kv#*=} ;;
            threads=*) threads=${kv#*=} ;;
            memory_mib=*) mem=${kv#*=} ;;
        esac
    done
    [[ -n "$n" && -n "$threads" && -n "$mem" ]] || { echo "slurm_sweep.sh: unexpected estimate from $VESICA: $est" >&2; exit 2; }
    (( n >= 1 )) || { echo "slurm_sweep.sh: $SWEEP has no points" >&2; exit 2; }
    CPUS=${CPUS:-$threads}
    MEM_MB=${MEM_MB:-$mem}
    array=$(sbatch --parsable --export=ALL --array="0-$((n - 1))" \
        --cpus-per-task="$CPUS" --mem="${MEM_MB}M" "$@" "$0")
    array=${array%%;*}
    summary=$(sbatch --parsable --export=ALL --dependency="afterany:$array" \
        --job-name=vesica-sweep-summary --cpus-per-task="$((JOBS * CPUS))" \
        --mem="$((JOBS * MEM_MB))M" --time=01:00:00 --output="slurm-%x-%j.out" "$@" \
        --wrap "\"$VESICA\" sweep \"$SWEEP\" -o \"$OUT\" --jobs $JOBS --threads $((JOBS * CPUS))")
    echo "submitted array job $array (tasks 0-$((n - 1)), one per point of $SWEEP," \
        "$CPUS cores and $MEM_MB MiB each)"
    echo "and summary job ${summary%%;*} (after the array): $OUT/summary.csv, $OUT/summary.h5"
    exit 0
fi

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    echo "slurm_sweep.sh: not in a SLURM array task; submit with: bash $0 submit (or sbatch $0)" >&2
    exit 2
fi

# A duration as squeue prints it (D-HH:MM:SS, H:MM:SS, MM:SS) in seconds; fails on UNLIMITED and the like.
slurm_seconds() {
    local t=$1 days=0 f
    [[ $t =~ ^([0-9]+-)?[0-9]+(:[0-9]+){0,2}$ ]] || return 1
    if [[ $t == *-* ]]; then days=${t%%-*}; t=${t#*-}; fi
    IFS=: read -r -a f <<< "$t"
    local s=0 x
    for x in "${f[@]}"; do s=$((s * 60 + 10#$x)); done
    echo $((10#$days * 86400 + s))
}

# MAX_HOURS from the time this allocation has left (unless given): vesica stops with a
# checkpoint WARN_SECONDS before the limit, or after half the time left if that is less.
if [[ -z "${MAX_HOURS:-}" ]]; then
    # This task, as ARRAYJOB_TASK (the array's first task has the array's job id).
    me=${SLURM_ARRAY_JOB_ID:+${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}}
    left=$(squeue -h -j "${me:-${SLURM_JOB_ID:-}}" -o %L 2>&1 || true)
    if ! secs=$(slurm_seconds "$left"); then
        echo "$(date -Is) task ${SLURM_ARRAY_TASK_ID}: no time limit known (squeue: ${left//$'\n'/ }):" \
            "vesica runs without --max-hours"
    else
        run=$((secs - WARN_SECONDS))
        (( run >= secs / 2 )) || run=$((secs / 2))
        (( run >= 1 )) || run=1
        MAX_HOURS=$(awk -v s="$run" 'BEGIN { printf "%.6f", s / 3600 }')
        echo "$(date -Is) task ${SLURM_ARRAY_TASK_ID}: ${left} left: --max-hours $MAX_HOURS"
    fi
fi
threads=()
[[ -n "${SLURM_CPUS_PER_TASK:-}" ]] && threads=(--threads "$SLURM_CPUS_PER_TASK")
limit=()
[[ -n "${MAX_HOURS:-}" ]] && limit=(--max-hours "$MAX_HOURS")

task=$SLURM_ARRAY_TASK_ID
n=$("$VESICA" sweep "$SWEEP" -o "$OUT" --count)
# OUT/point_<i>.h5, i zero-padded to at least three digits (as vesica names them).
last=$((n - 1))
digits=${#last}
(( digits >= 3 )) || digits=3
point=$(printf '%s/point_%0*d.h5' "$OUT" "$digits" "$task")

if [[ -f "$point.checkpoint" ]]; then
    cmd=("$VESICA" resume "$point" "${limit[@]}" "${threads[@]}")
else
    cmd=("$VESICA" sweep "$SWEEP" -o "$OUT" --task-index "$task" "${limit[@]}" "${threads[@]}")
fi

requeued=0
requeue() {
    local restarts=${SLURM_RESTART_COUNT:-0}
    # Once per allocation (the warning and --max-hours may both ask).
    (( requeued == 0 )) || return 0
    requeued=1
    if (( restarts >= MAX_RESTARTS )); then
        echo "$(date -Is) task $task: $restarts restarts already; leaving the point to the summary job"
        return 0
    fi
    echo "$(date -Is) task $task: requeued (restart $((restarts + 1))) to continue $point"
    scontrol requeue "${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}_$task"
}

warned=0
on_warning() {
    # SLURM's warning before the time limit: a checkpoint now, and the run goes on.
    warned=1
    echo "$(date -Is) task $task: time limit near: SIGUSR1 to vesica (checkpoint and go on)"
    kill -USR1 "$pid" 2>/dev/null || true
    # `vesica sweep` has no time limit of its own: stop it here and continue later.
    if [[ "${cmd[1]}" == sweep ]]; then
        requeue
    fi
}

echo "$(date -Is) $(hostname): point $task of $SWEEP into $OUT: ${cmd[*]}"
"${cmd[@]}" &
pid=$!
trap on_warning USR1
# SLURM's SIGTERM (time limit, scancel, requeue) reaches vesica itself, which then
# checkpoints and exits 130; passing it on would make it a second interrupt, which
# exits without a checkpoint. The script only stays to report the outcome.
trap 'echo "$(date -Is) task $task: SIGTERM: vesica checkpoints and stops"' TERM
# `wait` returns early (> 128) when a trapped signal arrives: wait until vesica is gone,
# then once more for its own exit status (127 if the last wait had it already).
rc=0
while :; do
    wait "$pid" && rc=0 || rc=$?
    kill -0 "$pid" 2>/dev/null || break
done
wait "$pid" 2>/dev/null && rc=0 || { last_rc=$?; (( last_rc == 127 )) || rc=$last_rc; }
trap - USR1 TERM

case $rc in
    0) echo "$(date -Is) task $task: done" ;;
    "$EXIT_TIME_LIMIT")
        echo "$(date -Is) task $task: stopped by --max-hours ${MAX_HOURS:-} with a checkpoint"
        requeue ;;
    "$EXIT_INTERRUPTED")
        echo "$(date -Is) task $task: interrupted with a checkpoint (SIGTERM or SIGINT)"
        (( warned )) || exit "$rc" ;;
    *) exit "$rc" ;;
esac
