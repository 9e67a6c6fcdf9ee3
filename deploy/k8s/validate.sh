#!/usr/bin/env bash
# Validates deploy/k8s/*.yaml as far as can be done without a cluster.
#
#   validate.sh                 schema + consistency checks
#   validate.sh TVAPF SPEC      also the dry run of the Jobs with that binary
#                               and spec (check.py --run)
#
# 1. Schema: kubernetes-validate (PyPI, pinned below), which ships the JSON
#    schemas generated from Kubernetes' OpenAPI spec, checks every manifest
#    in strict mode (an unknown or misspelt field is an error) against each
#    version in K8S_VERSIONS. It is installed into a venv on first use.
# 2. check.py: what no schema checks (SHARDS against completions, the two
#    Jobs agreeing on SHARDS, SWEEP, image and claim, $(VAR) references, ...).
# 3. With TVAPF and SPEC, check.py runs each index's command and the merge
#    here, as Kubernetes would expand them, and compares the merged sweep.json
#    with an unsharded run's.
# Not validated here: admission by a real API server (defaults, feature
# gates, quotas, policies), scheduling, the storage class, the image.
#
# Environment:
#   K8S_VERSIONS   Kubernetes versions to check against
#                  ("1.29.0 1.30.0 ... 1.37.0": 1.29 is the first with
#                  backoffLimitPerIndex enabled by default)
#   VALIDATE_VENV  the venv (/tmp/tvapf-k8s-validate-venv)
# Exit status: 0 all passed; 1 a check failed; 2 bad arguments; 3 the schema
# tool could not be installed (the other checks still ran).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[ $# -eq 0 ] || [ $# -eq 2 ] || { sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2; exit 2; }
versions=${K8S_VERSIONS:-1.29.0 1.30.0 1.31.0 1.32.0 1.33.0 1.34.0 1.35.0 1.36.0 1.37.0}
venv=${VALIDATE_VENV:-/tmp/tvapf-k8s-validate-venv}
tool_version=1.37.0
manifests=("$here"/*.yaml)

rc=0
schema=1
if [ ! -x "$venv/bin/kubernetes-validate" ] ||
  [ "$("$venv/bin/kubernetes-validate" --version 2>/dev/null | awk '{print $NF}')" != "$tool_version" ]; then
  echo "validate: installing kubernetes-validate==$tool_version into $venv" >&2
  { python3 -m venv "$venv" && "$venv/bin/pip" install -q "kubernetes-validate==$tool_version"; } >&2 || schema=0
fi

if [ $schema -eq 1 ]; then
  for v in $versions; do
    if out=$("$venv/bin/kubernetes-validate" --strict --quiet -k "$v" "${manifests[@]}" 2>&1); then
      echo "validate: schema of Kubernetes $v (strict): ${#manifests[@]} files pass" >&2
    else
      echo "validate: schema of Kubernetes $v (strict): FAILED" >&2
      printf '%s\n' "$out" | sed 's/^/  /' >&2
      rc=1
    fi
  done
  py=$venv/bin/python
else
  echo "validate: kubernetes-validate could not be installed: schema validation NOT done" >&2
  py=python3
fi

"$py" -c 'import yaml' 2>/dev/null || { echo "validate: no PyYAML for $py" >&2; exit 1; }
if [ $# -eq 2 ]; then
  "$py" "$here/check.py" "$here" --run "$1" "$2" || rc=1
else
  "$py" "$here/check.py" "$here" || rc=1
fi

if [ $rc -eq 0 ] && [ $schema -eq 0 ]; then
  rc=3
fi
exit $rc
