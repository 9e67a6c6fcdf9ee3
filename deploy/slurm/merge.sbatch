#!/usr/bin/env bash
#SBATCH --job-name=tvapf-merge
#SBATCH --cpus-per-task=1
# Joins the shard folders of a sweep into OUT/merged/sweep.json and
# OUT/merged/sweep.html, the same (wall times aside) as an unsharded run.
#
#   sbatch --dependency=afterok:ARRAY_JOB merge.sbatch OUT [SHARDS]
#
# Arguments, each also read from the environment of the same name:
#   OUT     the sweep's folder, holding shard-0 .. shard-(N-1)
#   SHARDS  N: merge exactly shard-0 .. shard-(N-1) and fail if one is
#           missing; without it, every OUT/shard-* there is
# Environment: TVAPF, the binary (default: tvapf on PATH).
# Exit status: tvapf's; 2 when this script's arguments are wrong or a shard
# folder is missing.
set -euo pipefail

fail() {
  echo "merge.sbatch: error: $*" >&2
  exit 2
}

OUT=${1:-${OUT:-}}
SHARDS=${2:-${SHARDS:-}}
TVAPF=${TVAPF:-tvapf}
[ -n "$OUT" ] || fail "no OUT (argument 1 or \$OUT)"
[ -d "$OUT" ] || fail "$OUT is not a folder"
command -v "$TVAPF" >/dev/null 2>&1 || fail "tvapf binary '$TVAPF' not found (set TVAPF)"

shards=()
if [ -n "$SHARDS" ]; then
  case $SHARDS in *[!0-9]* | 0) fail "SHARDS '$SHARDS' is not a positive integer" ;; esac
  for ((i = 0; i < SHARDS; i++)); do
    [ -d "$OUT/shard-$i" ] || fail "$OUT/shard-$i is missing (shard $i of $SHARDS did not run)"
    shards+=("$OUT/shard-$i")
  done
else
  while IFS= read -r d; do shards+=("$d"); done < <(
    find "$OUT" -mindepth 1 -maxdepth 1 -type d -name 'shard-*' | sort -V
  )
  [ ${#shards[@]} -gt 0 ] || fail "no shard-* folder in $OUT"
fi

echo "merge.sbatch: merging ${#shards[@]} shards into $OUT/merged" >&2
exec "$TVAPF" sweep merge "${shards[@]}" --out "$OUT/merged"
