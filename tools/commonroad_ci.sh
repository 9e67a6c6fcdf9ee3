#!/usr/bin/env bash
# CommonRoad's own drivability checker judges tvapf's solutions (run by
# .ci/run after the README's test command): a virtual environment with the
# pinned checker (tools/commonroad_requirements.txt), then
#   - ZAM_Over-1_1 and DEU_Test-1_1_T-1: tvapf's solution is accepted;
#   - ZAM-Ramp-1_1-T-1: rejected for the one reason no solution escapes
#     (the ego's rear lies off the map at its initial state) and the
#     checker's boundary mesh at the merge, nothing else (README,
#     "CommonRoad scenarios");
#   - the negative control: driving straight on into ZAM_Over-1_1's
#     obstacle is rejected for the collision.
# Usage: tools/commonroad_ci.sh [TVAPF_BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
tvapf=${1:-target/debug/tvapf}
data=${TVAPF_SHARED_DATA:-../shared/data}/commonroad
venv=${TVAPF_CR_VENV:-target/commonroad-venv}
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import commonroad_dc, triangle" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r tools/commonroad_requirements.txt
fi
py="$venv/bin/python"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail=0
for s in ZAM_Over-1_1 DEU_Test-1_1_T-1; do
  "$tvapf" run "$data/$s.xml" --out "$out/$s" >"$out/$s.log" 2>&1 ||
    { echo "commonroad: tvapf run $s failed:"; cat "$out/$s.log"; fail=1; continue; }
  if "$py" tools/commonroad_check.py "$data/$s.xml" "$out/$s/solution.xml" >"$out/$s.check" 2>&1; then
    echo "commonroad: $s accepted"; grep -E "^cost" "$out/$s.check" || true
  else
    echo "commonroad: $s REJECTED:"; cat "$out/$s.check"; fail=1
  fi
done
s=ZAM-Ramp-1_1-T-1
"$tvapf" run "$data/$s.xml" --out "$out/$s" >"$out/$s.log" 2>&1 || { cat "$out/$s.log"; fail=1; }
"$py" tools/commonroad_check.py "$data/$s.xml" "$out/$s/solution.xml" >"$out/$s.check" 2>&1 && rc=0 || rc=$?
failed=$(grep -E "^check .*: FAILED" "$out/$s.check" | cut -d: -f1 | tr '\n' ' ')
if [ "$rc" = 1 ] && [ "$failed" = "check road_boundary " ] && grep -q "collides at time steps \[0-" "$out/$s.check"; then
  echo "commonroad: $s rejected for the road boundary from its initial state on, as documented"
else
  echo "commonroad: $s: unexpected outcome (exit $rc):"; cat "$out/$s.check"; fail=1
fi
"$py" tools/commonroad_straight.py "$data/ZAM_Over-1_1.xml" "$out/straight.xml"
"$py" tools/commonroad_check.py "$data/ZAM_Over-1_1.xml" "$out/straight.xml" >"$out/straight.check" 2>&1 && rc=0 || rc=$?
if [ "$rc" = 1 ] && grep -q "^check collision: FAILED" "$out/straight.check"; then
  echo "commonroad: the negative control (straight into the obstacle) is rejected"
else
  echo "commonroad: the negative control was not rejected for its collision (exit $rc):"; cat "$out/straight.check"; fail=1
fi
exit $fail
