#!/usr/bin/env bash
# CI check of the Slurm path: a sweep run as a job array and merged must
# summarise to the same sweep.json as the same sweep run unsharded.
#
#   ci_check.sh TVAPF SPEC
#
#   TVAPF  the tvapf binary (e.g. target/release/tvapf)
#   SPEC   a small sweep spec (a few cases: each runs twice)
#
# Steps: start a one-node cluster (cluster.sh, needs root; installs
# slurm-wlm and munge if missing); run SPEC unsharded into WORK/local; run
# it as a SHARDS-task job array plus the dependent merge (submit.sh --wait)
# into WORK/slurm; compare WORK/local/sweep.json with
# WORK/slurm/merged/sweep.json; stop the cluster (on any exit).
#
# The comparison rule: both files are parsed as JSON and every object key
# whose name contains "wall" (any case: wall_s, wall_time_s, WallClock) is
# dropped, with its value, at every depth; what remains must be equal. Each
# case id must also be in exactly one shard's cases/ folder, and the shards'
# ids together must be the unsharded run's.
#
# Environment:
#   SHARDS            array tasks (3)
#   CI_CHECK_DIR      WORK (default: a new folder under /tmp); kept when the
#                     check fails or CI_CHECK_KEEP=1, removed otherwise
#   CI_CHECK_TIMEOUT  seconds the sharded run may take (1800)
# Exit status: 0 equal; 1 different or a run failed; 2 bad arguments.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[ $# -eq 2 ] || { sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2; exit 2; }
TVAPF=$(realpath -- "$1") || exit 2
SPEC=$(realpath -- "$2") || exit 2
[ -x "$TVAPF" ] || { echo "ci_check: $TVAPF is not executable" >&2; exit 2; }
[ -f "$SPEC" ] || { echo "ci_check: $SPEC: no such file" >&2; exit 2; }
SHARDS=${SHARDS:-3}
export TVAPF

t0=$(date +%s)
work=${CI_CHECK_DIR:-$(mktemp -d /tmp/tvapf-ci.XXXXXX)}
mkdir -p "$work"
work=$(realpath -- "$work")
ok=0

child=""
finish() {
  local rc=$?
  [ -z "$child" ] || kill -TERM "$child" 2>/dev/null || true
  "$here/cluster.sh" stop "$work/cluster" || rc=1
  if [ $ok -eq 1 ] && [ "${CI_CHECK_KEEP:-0}" != 1 ]; then
    rm -rf -- "$work"
  else
    echo "ci_check: files kept in $work" >&2
  fi
  echo "ci_check: $([ $ok -eq 1 ] && echo passed || echo FAILED) in $(($(date +%s) - t0)) s" >&2
  exit $rc
}
trap finish EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# bg LOG CMD...: runs CMD in the background, its output to LOG (- for
# stderr), and waits for it, so that a signal reaches the traps at once
# (and finish() ends CMD too).
bg() {
  local log=$1 rc=0
  shift
  if [ "$log" = - ]; then
    "$@" >&2 &
  else
    "$@" >"$log" 2>&1 &
  fi
  child=$!
  wait "$child" || rc=$?
  child=""
  return $rc
}

step() { echo "ci_check: [$(($(date +%s) - t0)) s] $*" >&2; }

step "starting a one-node Slurm cluster in $work/cluster"
"$here/cluster.sh" start "$work/cluster" >/dev/null
export SLURM_CONF=$work/cluster/slurm.conf

step "unsharded run into $work/local"
bg "$work/local.log" "$TVAPF" sweep "$SPEC" --out "$work/local" --jobs "$(nproc)" || {
  rc=$?
  tail -n 30 "$work/local.log" >&2
  step "the unsharded run exited $rc"
  exit 1
}

step "$SHARDS-task job array and merge into $work/slurm"
bg - timeout "${CI_CHECK_TIMEOUT:-1800}" \
  "$here/submit.sh" --wait "$SPEC" "$work/slurm" "$SHARDS" || {
  rc=$?
  for f in "$work"/slurm/logs/*.out; do
    [ -f "$f" ] || continue
    echo "--- $f" >&2
    tail -n 20 "$f" >&2
  done
  step "the sharded run failed (exit $rc)"
  exit 1
}

step "comparing sweep.json, keys containing 'wall' dropped"
python3 - "$work/local" "$work/slurm" "$SHARDS" <<'EOF'
import difflib, json, os, sys

local, slurm, shards = sys.argv[1], sys.argv[2], int(sys.argv[3])

def strip(v):
    """v without the keys whose name contains 'wall' (any case), at every depth."""
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if "wall" not in k.lower()}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v

def load(path):
    with open(path) as f:
        return strip(json.load(f))

def ids(folder):
    d = os.path.join(folder, "cases")
    return sorted(n[:-5] for n in os.listdir(d) if n.endswith(".json")) if os.path.isdir(d) else []

problems = []
a_path = os.path.join(local, "sweep.json")
b_path = os.path.join(slurm, "merged", "sweep.json")
a, b = load(a_path), load(b_path)
if a != b:
    da = json.dumps(a, indent=2, sort_keys=True).splitlines()
    db = json.dumps(b, indent=2, sort_keys=True).splitlines()
    diff = list(difflib.unified_diff(da, db, a_path, b_path, lineterm="", n=3))
    shown = diff[:200]
    problems.append("sweep.json differs (wall keys dropped):\n" + "\n".join(shown)
                    + ("\n... %d more diff lines" % (len(diff) - len(shown)) if len(diff) > len(shown) else ""))

where = {}
for i in range(shards):
    for cid in ids(os.path.join(slurm, "shard-%d" % i)):
        where.setdefault(cid, []).append(i)
twice = {c: s for c, s in where.items() if len(s) > 1}
if twice:
    problems.append("cases in more than one shard: " + ", ".join("%s %s" % (c, s) for c, s in sorted(twice.items())))
local_ids = set(ids(local))
missing, extra = sorted(local_ids - set(where)), sorted(set(where) - local_ids)
if missing:
    problems.append("cases of the unsharded run in no shard: " + ", ".join(missing))
if extra:
    problems.append("cases in a shard but not in the unsharded run: " + ", ".join(extra))

if problems:
    print("\n".join(problems), file=sys.stderr)
    sys.exit(1)
counts = [len([c for c, s in where.items() if s == [i]]) for i in range(shards)]
print("ci_check: equal: %d cases, per shard %s" % (len(local_ids), counts), file=sys.stderr)
EOF
ok=1
