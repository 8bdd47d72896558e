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
#   VESICA      the binary            (default ./target/release/vesica)
#   JOBS        points run at once by the summary job if it has points left (default 1)
#   MAX_HOURS   wall-time limit of a continued point, `vesica resume --max-hours`
#               (default 0.9: keep it below the --time line, 1 hour, minus the warning)
#   MAX_RESTARTS  how often one task may requeue itself (default 20)
#   e.g.  SWEEP=my_sweep.toml OUT=my_sweep MAX_HOURS=11.8 bash scripts/slurm_sweep.sh submit
#
# Sizing the array: one task per point, --array=0-(N-1). `submit` asks vesica itself:
# N=$(vesica sweep SWEEP -o OUT --count), the same count (and the same validation of
# the sweep file) that the tasks will use. With plain sbatch, override the line below:
# sbatch --array=0-$(( $(./target/release/vesica sweep SWEEP -o OUT --count) - 1 )) ...;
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
# Points longer than the time limit use vesica's long-run controls, `--max-hours H` on
# run/resume (checkpoint and stop, exit code 3) and SIGUSR1 (checkpoint and go on),
# added together with this script's use of them (`vesica resume --help` lists the flag;
# an older vesica would be killed by the SIGUSR1 below):
#   - `#SBATCH --signal=B:USR1@300`: five minutes before the limit SLURM sends SIGUSR1 to
#     this script, which passes it on to vesica: vesica writes a checkpoint at its next
#     block boundary and goes on (the result stays bitwise that of an uninterrupted
#     run). A task running `vesica sweep` (which has no time limit of its own) then
#     requeues itself: SLURM stops it (SIGTERM: vesica checkpoints again and exits 130)
#     and starts it again later.
#   - A task whose point has a checkpoint (an earlier run of the task was stopped)
#     continues it with `vesica resume OUT/point_<i>.h5 --max-hours $MAX_HOURS`: vesica
#     checkpoints and stops by itself before MAX_HOURS have passed, with exit code 3,
#     and the task requeues itself again; exit 0 when the point is complete.
#   The requeues need `--requeue` (below) and stop after MAX_RESTARTS; the summary job
#   continues whatever is left. Without SLURM's warning (another --signal, or none), a
#   task stopped by its time limit still gets SIGTERM first: vesica checkpoints and
#   exits 130, and the summary job (or resubmitting the array) continues the point.
#
# Resources: annealing uses one core per point; a tempering scene runs its replicas on
# all the task's cores (set --cpus-per-task to sampler.replicas). The time limit is per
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
VESICA=${VESICA:-./target/release/vesica}
JOBS=${JOBS:-1}
MAX_HOURS=${MAX_HOURS:-0.9}
MAX_RESTARTS=${MAX_RESTARTS:-20}
export SWEEP OUT VESICA JOBS MAX_HOURS MAX_RESTARTS

# Exit codes of vesica (README, "Exit codes").
EXIT_TIME_LIMIT=3
EXIT_INTERRUPTED=130

if [[ "${1:-}" == submit ]]; then
    [[ -x "$VESICA" ]] || { echo "slurm_sweep.sh: no binary $VESICA (run ./scripts/setup.sh)" >&2; exit 2; }
    # vesica validates the sweep file and prints its number of points (exit 2, with the
    # reason on stderr, if the file is bad).
    n=$("$VESICA" sweep "$SWEEP" -o "$OUT" --count)
    (( n >= 1 )) || { echo "slurm_sweep.sh: $SWEEP has no points" >&2; exit 2; }
    array=$(sbatch --parsable --export=ALL --array="0-$((n - 1))" "$0")
    array=${array%%;*}
    summary=$(sbatch --parsable --export=ALL --dependency="afterany:$array" \
        --job-name=vesica-sweep-summary --cpus-per-task="$JOBS" --mem=1G --time=01:00:00 \
        --output="slurm-%x-%j.out" \
        --wrap "\"$VESICA\" sweep \"$SWEEP\" -o \"$OUT\" --jobs $JOBS")
    echo "submitted array job $array (tasks 0-$((n - 1)), one per point of $SWEEP)"
    echo "and summary job ${summary%%;*} (after the array): $OUT/summary.csv, $OUT/summary.h5"
    exit 0
fi

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    echo "slurm_sweep.sh: not in a SLURM array task; submit with: bash $0 submit (or sbatch $0)" >&2
    exit 2
fi

task=$SLURM_ARRAY_TASK_ID
n=$("$VESICA" sweep "$SWEEP" -o "$OUT" --count)
# OUT/point_<i>.h5, i zero-padded to at least three digits (as vesica names them).
last=$((n - 1))
digits=${#last}
(( digits >= 3 )) || digits=3
point=$(printf '%s/point_%0*d.h5' "$OUT" "$digits" "$task")

if [[ -f "$point.checkpoint" ]]; then
    cmd=("$VESICA" resume "$point" --max-hours "$MAX_HOURS")
else
    cmd=("$VESICA" sweep "$SWEEP" -o "$OUT" --task-index "$task")
fi

requeue() {
    local restarts=${SLURM_RESTART_COUNT:-0}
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
        echo "$(date -Is) task $task: stopped by --max-hours $MAX_HOURS with a checkpoint"
        requeue ;;
    "$EXIT_INTERRUPTED")
        echo "$(date -Is) task $task: interrupted with a checkpoint (SIGTERM or SIGINT)"
        (( warned )) || exit "$rc" ;;
    *) exit "$rc" ;;
esac
