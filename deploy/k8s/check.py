#!/usr/bin/env python3
"""Checks of deploy/k8s that no schema makes, and a local dry run of its Jobs.

    check.py DIR                       the checks below on DIR/*.yaml
    check.py DIR --run TVAPF SPEC      also run the Jobs' commands here

The checks: the sweep Job is Indexed, restartPolicy Never, with a retry limit
and resource requests; its SHARDS equals completions; the merge Job has the
same SHARDS, SWEEP, image and claim; both mount the claim of pvc.yaml, which
is ReadWriteMany; every $(VAR) in command and args names a variable the
container has (Kubernetes leaves an unknown one as literal text, silently);
names that refer to containers and volumes exist.

The dry run: each index I of the sweep Job, then the merge Job, runs here as
the container would, its env resolved (the completion index, requests.cpu)
and command and args expanded by Kubernetes' rules (a port of
k8s.io/kubernetes third_party/forked/golang/expansion), with TVAPF as the
image's `tvapf` (ENTRYPOINT), SPEC for $SPEC, and the claim's mount path
mapped to a folder under a temporary directory. Then SPEC runs unsharded and
the two sweep.json must be equal once every key containing "wall" is dropped
(deploy/slurm/ci_check.sh's rule); and the merge must exit 2 when a shard
folder is missing. Not covered: the scheduler, the image, the volume.
"""
import difflib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

import yaml

INDEX_ANNOTATION = "batch.kubernetes.io/job-completion-index"
problems = []


def problem(msg):
    problems.append(msg)


# ---- Kubernetes' $(VAR) expansion -------------------------------------------

def expand(s, mapping):
    """Kubernetes' expansion of $(VAR) in env values, command and args:
    $(NAME) is NAME's value, or left as is when NAME is unknown; $$ is $."""
    out, i, n = [], 0, len(s)
    while i < n:
        c = s[i]
        if c == "$" and i + 1 < n:
            nxt = s[i + 1]
            if nxt == "$":
                out.append("$")
                i += 2
            elif nxt == "(":
                j = s.find(")", i + 2)
                if j < 0:
                    out.append("$(")
                    i += 2
                else:
                    out.append(mapping(s[i + 2:j]))
                    i = j + 1
            else:
                out.append("$" + nxt)
                i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


def lookup(env, unknown=None):
    def f(name):
        if name in env:
            return env[name]
        if unknown is not None:
            unknown.append(name)
        return "$(" + name + ")"
    return f


# ---- reading the manifests ---------------------------------------------------

def load(folder):
    docs = []
    for name in sorted(os.listdir(folder)):
        if name.endswith((".yaml", ".yml")):
            with open(os.path.join(folder, name)) as f:
                for d in yaml.safe_load_all(f):
                    if d is not None:
                        docs.append((name, d))
    return docs


def one(docs, kind, pred, what):
    found = [(n, d) for n, d in docs if d.get("kind") == kind and pred(d)]
    if len(found) != 1:
        problem("expected one %s, found %d" % (what, len(found)))
        return None, None
    return found[0]


def env_list(container):
    return container.get("env") or []


def static_env(container):
    return {e["name"]: e["value"] for e in env_list(container) if "value" in e}


def resolve_env(container, index, containers):
    """The container's environment as the kubelet builds it, for one index."""
    env = {}
    if index is not None:
        env["JOB_COMPLETION_INDEX"] = str(index)
    for e in env_list(container):
        name = e["name"]
        if "value" in e:
            env[name] = expand(str(e["value"]), lookup(env))
        elif "valueFrom" in e:
            vf = e["valueFrom"]
            if "fieldRef" in vf:
                path = vf["fieldRef"]["fieldPath"]
                if INDEX_ANNOTATION in path and index is not None:
                    env[name] = str(index)
                else:
                    problem("%s: fieldRef %s cannot be resolved here" % (name, path))
            elif "resourceFieldRef" in vf:
                r = vf["resourceFieldRef"]
                c = containers.get(r.get("containerName", container["name"]))
                if c is None:
                    problem("%s: resourceFieldRef names no container %r" % (name, r.get("containerName")))
                    continue
                kind, res = r["resource"].split(".", 1)
                q = ((c.get("resources") or {}).get(kind) or {}).get(res)
                if q is None:
                    problem("%s: container %s has no %s" % (name, c["name"], r["resource"]))
                    continue
                if res != "cpu":
                    problem("%s: only cpu resourceFieldRefs are simulated" % name)
                    continue
                val = cpu(q) / cpu(r.get("divisor", "1"))
                env[name] = str(max(1, math.ceil(val)))
    return env


def cpu(q):
    q = str(q)
    return float(q[:-1]) / 1000 if q.endswith("m") else float(q)


def pod_spec(job):
    return job["spec"]["template"]["spec"]


def claim_mounts(spec, claim):
    """The mount paths of the volume(s) backed by the claim."""
    vols = {v["name"] for v in spec.get("volumes", [])
            if (v.get("persistentVolumeClaim") or {}).get("claimName") == claim}
    return [m["mountPath"] for c in spec["containers"] for m in c.get("volumeMounts", [])
            if m["name"] in vols]


def check_pod(fname, job):
    spec = pod_spec(job)
    if spec.get("restartPolicy") != "Never":
        problem("%s: restartPolicy is %r, not Never" % (fname, spec.get("restartPolicy")))
    vols = {v["name"] for v in spec.get("volumes", [])}
    containers = {c["name"]: c for c in spec["containers"]}
    for c in spec["containers"]:
        for m in c.get("volumeMounts", []):
            if m["name"] not in vols:
                problem("%s: container %s mounts an undefined volume %s" % (fname, c["name"], m["name"]))
        req = (c.get("resources") or {}).get("requests") or {}
        for r in ("cpu", "memory"):
            if r not in req:
                problem("%s: container %s requests no %s" % (fname, c["name"], r))
        env = {e["name"]: "x" for e in env_list(c)}
        if job["spec"].get("completionMode") == "Indexed":
            env["JOB_COMPLETION_INDEX"] = "0"
        for s in (c.get("command") or []) + (c.get("args") or []):
            unknown = []
            expand(str(s), lookup(env, unknown))
            for u in unknown:
                problem("%s: container %s: $(%s) names no variable of the container "
                        "(Kubernetes would pass it on literally)" % (fname, c["name"], u))
    rules = ((job["spec"].get("podFailurePolicy") or {}).get("rules")) or []
    for r in rules:
        cn = (r.get("onExitCodes") or {}).get("containerName")
        if cn is not None and cn not in containers:
            problem("%s: podFailurePolicy names no container %s" % (fname, cn))
        if r.get("action") == "FailIndex" and "backoffLimitPerIndex" not in job["spec"]:
            problem("%s: FailIndex needs backoffLimitPerIndex" % fname)
    if rules and job["spec"].get("podReplacementPolicy", "Failed") != "Failed":
        problem("%s: podFailurePolicy needs podReplacementPolicy Failed" % fname)
    return spec, containers


def checks(folder):
    docs = load(folder)
    pvc_file, pvc = one(docs, "PersistentVolumeClaim", lambda d: True, "PersistentVolumeClaim")
    sw_file, sweep = one(docs, "Job", lambda d: d["spec"].get("completionMode") == "Indexed",
                         "Indexed Job (the sweep)")
    mg_file, merge = one(docs, "Job", lambda d: d["spec"].get("completionMode") != "Indexed",
                         "non-indexed Job (the merge)")
    if not (pvc and sweep and merge):
        return None
    claim = pvc["metadata"]["name"]
    if "ReadWriteMany" not in pvc["spec"].get("accessModes", []):
        problem("%s: the claim is not ReadWriteMany; pods on several nodes write to it" % pvc_file)

    sspec, scont = check_pod(sw_file, sweep)
    mspec, mcont = check_pod(mg_file, merge)
    js = sweep["spec"]
    n = js.get("completions")
    if not isinstance(n, int) or n < 1:
        problem("%s: completions %r is not a positive integer" % (sw_file, n))
        return None
    if js.get("parallelism", 1) > n:
        problem("%s: parallelism %s exceeds completions %s" % (sw_file, js.get("parallelism"), n))
    if "backoffLimitPerIndex" not in js and "backoffLimit" not in js:
        problem("%s: neither backoffLimitPerIndex nor backoffLimit is set" % sw_file)
    if "backoffLimit" not in merge["spec"]:
        problem("%s: backoffLimit is not set (the default retries 6 times)" % mg_file)

    sc = scont.get("tvapf")
    mc = mcont.get("tvapf")
    if sc is None or mc is None:
        problem("both Jobs need a container named tvapf")
        return None
    senv, menv = static_env(sc), static_env(mc)
    if senv.get("SHARDS") != str(n):
        problem("%s: env SHARDS=%r but completions=%d" % (sw_file, senv.get("SHARDS"), n))
    for k in ("SHARDS", "SWEEP"):
        if senv.get(k) != menv.get(k):
            problem("env %s differs: %s has %r, %s has %r" % (k, sw_file, senv.get(k), mg_file, menv.get(k)))
    if sc.get("image") != mc.get("image"):
        problem("the Jobs run different images: %r, %r" % (sc.get("image"), mc.get("image")))
    args = sc.get("args") or []
    if "--shard" not in args or args[args.index("--shard") + 1] != "$(JOB_COMPLETION_INDEX)/$(SHARDS)":
        problem("%s: args lack --shard $(JOB_COMPLETION_INDEX)/$(SHARDS)" % sw_file)
    if "--out" not in args:
        problem("%s: args lack --out" % sw_file)
    sm, mm = claim_mounts(sspec, claim), claim_mounts(mspec, claim)
    if not sm or not mm:
        problem("both Jobs must mount the claim %s" % claim)
        return None
    if sm != mm:
        problem("the Jobs mount the claim at different paths: %s, %s" % (sm, mm))
    out = args[args.index("--out") + 1] if "--out" in args else ""
    if not out.startswith(sm[0] + "/"):
        problem("%s: --out %s is not on the claim (mounted at %s)" % (sw_file, out, sm[0]))
    return dict(n=n, sweep=sweep, merge=merge, sc=sc, mc=mc, scont=scont, mcont=mcont, mount=sm[0])


# ---- the dry run -------------------------------------------------------------

def strip_wall(v):
    if isinstance(v, dict):
        return {k: strip_wall(x) for k, x in v.items() if "wall" not in k.lower()}
    if isinstance(v, list):
        return [strip_wall(x) for x in v]
    return v


def argv_of(container, env, entrypoint, mount, local):
    argv = [expand(str(s), lookup(env)) for s in (container.get("command") or entrypoint)]
    argv += [expand(str(s), lookup(env)) for s in (container.get("args") or [])]
    # The claim's mount path, wherever it occurs, is the local folder.
    return [re.sub(re.escape(mount) + r"(?=/|\"|'|$|\s)", local, a) for a in argv]


def run(argv, env, bindir, log):
    e = dict(os.environ)
    e.update(env)
    e["PATH"] = bindir + os.pathsep + e.get("PATH", "")
    with open(log, "w") as f:
        return subprocess.run(argv, env=e, stdout=f, stderr=subprocess.STDOUT).returncode


def dry_run(folder, c, tvapf, spec):
    dockerfile = os.path.join(folder, "..", "Dockerfile")
    m = re.search(r"^ENTRYPOINT\s+(\[.*\])\s*$", open(dockerfile).read(), re.M)
    if not m:
        problem("deploy/Dockerfile has no ENTRYPOINT [...] line")
        return
    entrypoint = json.loads(m.group(1))
    tmp = tempfile.mkdtemp(prefix="tvapf-k8s-run.")
    bindir = os.path.join(tmp, "bin")
    os.makedirs(bindir)
    os.symlink(os.path.abspath(tvapf), os.path.join(bindir, "tvapf"))
    # The image's /usr/local/bin/tvapf is TVAPF here.
    entrypoint = ["tvapf" if a == "/usr/local/bin/tvapf" else a for a in entrypoint]
    local = os.path.join(tmp, "claim")
    os.makedirs(local)
    ok = True
    for i in range(c["n"]):
        env = resolve_env(c["sc"], i, c["scont"])
        env["SPEC"] = os.path.abspath(spec)
        argv = argv_of(c["sc"], env, entrypoint, c["mount"], local)
        if i == 0:
            print("check: index 0 runs: %s" % " ".join(argv), file=sys.stderr)
        rc = run(argv, env, bindir, os.path.join(tmp, "index-%d.log" % i))
        if rc != 0:
            problem("index %d exited %d (log %s)" % (i, rc, os.path.join(tmp, "index-%d.log" % i)))
            ok = False
    if not ok:
        return
    menv = resolve_env(c["mc"], None, c["mcont"])
    argv = argv_of(c["mc"], menv, entrypoint, c["mount"], local)
    rc = run(argv, menv, bindir, os.path.join(tmp, "merge.log"))
    if rc != 0:
        problem("the merge exited %d (log %s)" % (rc, os.path.join(tmp, "merge.log")))
        return
    sweep_dir = os.path.join(local, menv["SWEEP"])
    unsharded = os.path.join(tmp, "unsharded")
    rc = run([os.path.abspath(tvapf), "sweep", os.path.abspath(spec), "--out", unsharded],
             {}, bindir, os.path.join(tmp, "unsharded.log"))
    if rc != 0:
        problem("the unsharded run exited %d" % rc)
        return
    a_path = os.path.join(unsharded, "sweep.json")
    b_path = os.path.join(sweep_dir, "merged", "sweep.json")
    a, b = (strip_wall(json.load(open(p))) for p in (a_path, b_path))
    if a != b:
        diff = difflib.unified_diff(json.dumps(a, indent=2, sort_keys=True).splitlines(),
                                    json.dumps(b, indent=2, sort_keys=True).splitlines(),
                                    a_path, b_path, lineterm="")
        problem("merged sweep.json differs from the unsharded one (wall keys dropped):\n"
                + "\n".join(list(diff)[:200]))
        return
    # A missing shard folder must fail the merge with exit 2.
    menv_missing = dict(menv, SHARDS=str(c["n"] + 1))
    argv = argv_of(c["mc"], menv_missing, entrypoint, c["mount"], local)
    rc = run(argv, menv_missing, bindir, os.path.join(tmp, "merge-missing.log"))
    if rc != 2:
        problem("the merge with shard-%d missing exited %d, not 2" % (c["n"], rc))
        return
    shutil.rmtree(tmp)
    print("check: dry run: %d indexes and the merge give the unsharded sweep.json" % c["n"],
          file=sys.stderr)


def main(argv):
    if len(argv) not in (1, 4) or (len(argv) == 4 and argv[1] != "--run"):
        print(__doc__, file=sys.stderr)
        return 2
    folder = argv[0]
    c = checks(folder)
    if c is not None and not problems and len(argv) == 4:
        dry_run(folder, c, argv[2], argv[3])
    if problems:
        for p in problems:
            print("check: " + p, file=sys.stderr)
        return 1
    print("check: manifests consistent", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
