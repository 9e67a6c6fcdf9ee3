#!/usr/bin/env bash
# Submits a sharded tvapf sweep to Slurm: a job array of SHARDS tasks
# (sweep.sbatch) and a merge job (merge.sbatch) that starts when every task
# succeeded.
#
#   submit.sh [options] SPEC OUT SHARDS
#
#   SPEC    the sweep spec (.toml), on a file system the nodes share
#   OUT     the sweep's folder, shared too: task I writes OUT/shard-I, the
#           merge writes OUT/merged/{sweep.json,sweep.html}; Slurm's logs go
#           to OUT/logs/shard-I.out and OUT/logs/merge.out (appended to, so
#           a requeued or resumed task keeps the earlier lines); OUT/submit.env
#           records the spec, SHARDS, the binary and the job ids
#   SHARDS  the number of array tasks (shards)
# Options:
#   --wait            block until the merge job ended; exit with its exit code
#                     (non-zero too when a shard failed: the merge is then
#                     cancelled, its dependency never being met); polls
#                     slurmctld every SUBMIT_POLL seconds (2)
#   --cpus N          CPUs per shard task, passed on as tvapf's --jobs (1)
#   --max-parallel P  at most P tasks of the array at once (sbatch --array=...%P)
#   --resume          OUT may hold an earlier submission of the same spec with
#                     the same SHARDS: keep its finished cases (tvapf sweep
#                     --resume); without it, submit.sh refuses such an OUT
#   KEEP_RECORDINGS=failing|all in the environment is passed on as tvapf's
#   --keep-recordings.
# Environment:
#   TVAPF       the tvapf binary the tasks run (default: tvapf on the nodes'
#               PATH); a path is made absolute here
#   SLURM_CONF  which cluster (a real cluster's clients need none)
#   SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, ...: sbatch's own
#               input variables apply to both jobs
# Prints ARRAY_JOB=<id> and MERGE_JOB=<id> on stdout, one a line.
# Exit status: 0 submitted (or, with --wait, the merge succeeded); 2 bad
# arguments; else sbatch's or the merge job's.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

usage() {
  sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//' >&2
  exit 2
}
fail() {
  echo "submit.sh: error: $*" >&2
  exit 2
}

wait=0 resume=0 cpus=1 maxpar="" pos=()
while [ $# -gt 0 ]; do
  case $1 in
    --wait) wait=1 ;;
    --resume) resume=1 ;;
    --cpus) [ $# -ge 2 ] || usage; cpus=$2; shift ;;
    --cpus=*) cpus=${1#*=} ;;
    --max-parallel) [ $# -ge 2 ] || usage; maxpar=$2; shift ;;
    --max-parallel=*) maxpar=${1#*=} ;;
    -h | --help) usage ;;
    -*) fail "unknown option $1" ;;
    *) pos+=("$1") ;;
  esac
  shift
done
[ ${#pos[@]} -eq 3 ] || usage
SPEC=${pos[0]} OUT=${pos[1]} SHARDS=${pos[2]}

case $SHARDS in '' | *[!0-9]* | 0*) fail "SHARDS '$SHARDS' is not a positive integer" ;; esac
case $cpus in '' | *[!0-9]* | 0*) fail "--cpus '$cpus' is not a positive integer" ;; esac
case $maxpar in *[!0-9]* | 0*) fail "--max-parallel '$maxpar' is not a positive integer" ;; esac
[ -f "$SPEC" ] || fail "$SPEC: no such file"
command -v sbatch >/dev/null 2>&1 || fail "sbatch not found (no Slurm client here)"

SPEC=$(realpath -- "$SPEC")
OUT=$(realpath -m -- "$OUT")
TVAPF=${TVAPF:-tvapf}
case $TVAPF in */*) TVAPF=$(realpath -- "$TVAPF") ;; esac
case $TVAPF${KEEP_RECORDINGS:-} in *,*) fail "TVAPF or KEEP_RECORDINGS holds a comma (sbatch --export splits on commas)" ;; esac

# OUT/submit.env records what was submitted into OUT; a second submission
# into the same OUT must say --resume and keep the number of shards (case k
# is in shard k % SHARDS).
if [ -f "$OUT/submit.env" ] || compgen -G "$OUT/shard-*" >/dev/null; then
  [ $resume -eq 1 ] || fail "$OUT holds an earlier submission: remove it, or pass --resume to keep its cases"
  prev=$(sed -n 's/^SHARDS=//p' "$OUT/submit.env" 2>/dev/null | tail -n1)
  [ -z "$prev" ] || [ "$prev" = "$SHARDS" ] ||
    fail "$OUT was submitted with $prev shards, not $SHARDS: --resume needs the same number"
fi
mkdir -p "$OUT/logs"
# The tasks' environment: the caller's, with these set whatever a site's
# SBATCH_EXPORT says.
export_env=ALL,TVAPF=$TVAPF,RESUME=$resume${KEEP_RECORDINGS:+,KEEP_RECORDINGS=$KEEP_RECORDINGS}

array=0-$((SHARDS - 1))${maxpar:+%$maxpar}
array_id=$(sbatch --parsable --array="$array" --cpus-per-task="$cpus" --export="$export_env" \
  --output="$OUT/logs/shard-%a.out" --open-mode=append \
  "$here/sweep.sbatch" "$SPEC" "$OUT" "$SHARDS")
array_id=${array_id%%;*}
echo "ARRAY_JOB=$array_id"
printf 'SPEC=%q\nSHARDS=%s\nTVAPF=%q\nARRAY_JOB=%s\n' "$SPEC" "$SHARDS" "$TVAPF" "$array_id" >>"$OUT/submit.env"

merge_args=(--parsable --dependency="afterok:$array_id" --kill-on-invalid-dep=yes --export="$export_env"
  --output="$OUT/logs/merge.out" --open-mode=append "$here/merge.sbatch" "$OUT" "$SHARDS")

merge_id=$(sbatch "${merge_args[@]}")
merge_id=${merge_id%%;*}
echo "MERGE_JOB=$merge_id" | tee -a "$OUT/submit.env"
[ $wait -eq 1 ] || exit 0

# job_fields ID: a line per job (per task of an array) of
# "ArrayTaskId JobState ExitCode Reason", while slurmctld still holds it
# (MinJobAge, 300 s by default).
job_fields() {
  scontrol -o show job "$1" 2>/dev/null | awk '{
    delete f
    for (i = 1; i <= NF; i++) { k = $i; sub(/=.*/, "", k); v = $i; sub(/^[^=]*=/, "", v); f[k] = v }
    n = split("ArrayTaskId JobState ExitCode Reason", ks, " ")
    for (i = 1; i <= n; i++) printf "%s%s", (ks[i] in f ? f[ks[i]] : "-"), (i < n ? " " : "\n")
  }' | sort -V
}

# Wait for the merge by asking slurmctld every SUBMIT_POLL seconds (2).
# Not sbatch --wait: its looks grow further apart (a finished merge went
# unseen for 32 s), and it exits 0 for a merge cancelled because a shard
# failed (both seen with Slurm 22.05).
poll=${SUBMIT_POLL:-2}
state="" code="" misses=0
while :; do
  read -r _ state code reason < <(job_fields "$merge_id" | head -n1) || state=""
  case $state in
    COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | PREEMPTED | OUT_OF_MEMORY | BOOT_FAIL | DEADLINE)
      break ;;
    PENDING)
      misses=0
      if [ "$reason" = DependencyNeverSatisfied ]; then
        # Where --kill-on-invalid-dep is not honoured, the merge would wait forever.
        scancel "$merge_id" 2>/dev/null || true
        state=CANCELLED
        break
      fi ;;
    "")
      misses=$((misses + 1))
      if [ $misses -ge 30 ]; then
        state=UNKNOWN
        break
      fi ;;
    *) misses=0 ;;
  esac
  sleep "$poll"
done
rc=0
if [ "$state" != COMPLETED ]; then
  rc=${code%%:*}
  case $rc in '' | *[!0-9]* | 0) rc=1 ;; esac
fi
if [ "$rc" -ne 0 ]; then
  echo "submit.sh: the sweep did not complete: merge job $merge_id $state (exit ${code:-?}); the shard tasks:" >&2
  job_fields "$array_id" | awk '{ printf "  shard %s: %s, exit code %s\n", $1, $2, $3 }' >&2 || true
  echo "submit.sh: logs in $OUT/logs" >&2
else
  echo "submit.sh: merged into $OUT/merged" >&2
fi
exit "$rc"
