#!/usr/bin/env bash
#SBATCH --job-name=tvapf-sweep
#SBATCH --cpus-per-task=1
# One shard of a tvapf sweep, as one task of a Slurm job array.
#
#   sbatch --array=0-$((N-1)) sweep.sbatch SPEC OUT [SHARDS]
#
# Task I of an N-task array runs
#   $TVAPF sweep SPEC --out OUT/shard-I --shard I/N --jobs $SLURM_CPUS_PER_TASK
# so the N tasks together run every case once (case k runs in shard k % N).
# submit.sh submits this and the merge; use it directly only to re-run shards.
#
# Arguments, each also read from the environment of the same name:
#   SPEC    the sweep spec (.toml); an absolute path, as the task may start
#           in another folder
#   OUT     the sweep's folder; this task writes OUT/shard-I
#   SHARDS  N, the number of shards of the whole sweep. Default: the size of
#           this array (SLURM_ARRAY_TASK_COUNT, or MAX - MIN + 1 where Slurm
#           does not set it). Set it to re-run some shards of an N-shard sweep:
#             SHARDS=8 RESUME=1 sbatch --array=3,5 sweep.sbatch SPEC OUT
# Environment:
#   TVAPF            the binary (default: tvapf on PATH)
#   RESUME=1         pass --resume (keep the cases already written); also on
#                    when Slurm requeued the task (SLURM_RESTART_COUNT > 0)
#   KEEP_RECORDINGS  failing|all: pass --keep-recordings
# Exit status: tvapf's (0 finished whatever the verdicts, 2 bad input);
# 2 when this script's own arguments are wrong.
set -euo pipefail

fail() {
  echo "sweep.sbatch: error: $*" >&2
  exit 2
}

SPEC=${1:-${SPEC:-}}
OUT=${2:-${OUT:-}}
SHARDS=${3:-${SHARDS:-}}
TVAPF=${TVAPF:-tvapf}
[ -n "$SPEC" ] || fail "no SPEC (argument 1 or \$SPEC)"
[ -n "$OUT" ] || fail "no OUT (argument 2 or \$OUT)"
[ -n "${SLURM_ARRAY_TASK_ID:-}" ] || fail "not a job array task: submit with sbatch --array=0-\$((N-1))"

task=$SLURM_ARRAY_TASK_ID
size=${SLURM_ARRAY_TASK_COUNT:-}
if [ -z "$size" ] && [ -n "${SLURM_ARRAY_TASK_MAX:-}" ] && [ -n "${SLURM_ARRAY_TASK_MIN:-}" ]; then
  size=$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))
fi
if [ -z "$SHARDS" ]; then
  # The array itself must be 0..N-1 for its size to be N.
  [ -n "$size" ] || fail "cannot tell the number of shards: set SHARDS"
  if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ] || [ "${SLURM_ARRAY_TASK_STEP:-1}" != 1 ] ||
    { [ -n "${SLURM_ARRAY_TASK_MAX:-}" ] && [ $((SLURM_ARRAY_TASK_MAX + 1)) != "$size" ]; }; then
    fail "array is not 0-$((size - 1)) (min ${SLURM_ARRAY_TASK_MIN:-?}, max ${SLURM_ARRAY_TASK_MAX:-?}, step ${SLURM_ARRAY_TASK_STEP:-?}): set SHARDS to the sweep's number of shards"
  fi
  SHARDS=$size
fi
case $SHARDS in '' | *[!0-9]* | 0) fail "SHARDS '$SHARDS' is not a positive integer" ;; esac
[ "$task" -lt "$SHARDS" ] || fail "task $task is outside 0..$((SHARDS - 1))"
command -v "$TVAPF" >/dev/null 2>&1 || fail "tvapf binary '$TVAPF' not found (set TVAPF)"

args=(sweep "$SPEC" --out "$OUT/shard-$task" --shard "$task/$SHARDS" --jobs "${SLURM_CPUS_PER_TASK:-1}")
if [ "${RESUME:-0}" = 1 ] || [ "${SLURM_RESTART_COUNT:-0}" -gt 0 ]; then
  args+=(--resume)
fi
if [ -n "${KEEP_RECORDINGS:-}" ]; then
  args+=(--keep-recordings "$KEEP_RECORDINGS")
fi

mkdir -p "$OUT"
echo "sweep.sbatch: job ${SLURM_ARRAY_JOB_ID:-?}_$task on $(hostname -s): $TVAPF ${args[*]}" >&2
exec "$TVAPF" "${args[@]}"
