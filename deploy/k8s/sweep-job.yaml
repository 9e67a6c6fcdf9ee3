# A tvapf sweep as a Kubernetes Indexed Job: pod I of N runs
#   tvapf sweep $SPEC --out /sweeps/$SWEEP/shard-I --shard I/N --jobs CPUS --resume
# on the shared claim tvapf-sweeps (pvc.yaml); merge-job.yaml then joins the
# shards into /sweeps/$SWEEP/merged. Needs Kubernetes 1.29 or later
# (backoffLimitPerIndex, FailIndex); validate.sh checks it against 1.29–1.37.
#
# Before applying, set:
#   completions, parallelism  N shards; pods running at once
#   env SHARDS                N again (the pods cannot read spec.completions);
#                             validate.sh checks the two agree
#   env SWEEP                 the sweep's folder on the claim: a new name per
#                             run, since retried pods resume (--resume) what
#                             they find there
#   env SPEC                  a spec in the image (/opt/tvapf/sweeps/*.toml), or
#                             /etc/tvapf/spec.toml from the ConfigMap
#                             tvapf-sweep-spec (see volumes)
#   image                     where you pushed deploy/Dockerfile's image
apiVersion: batch/v1
kind: Job
metadata:
  name: tvapf-sweep
  labels:
    app.kubernetes.io/name: tvapf
    app.kubernetes.io/component: sweep
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  # Each index is retried on its own, twice; the Job fails at the end if an
  # index still failed, after every other index ran.
  backoffLimitPerIndex: 2
  # A replacement pod starts only once the failed one is gone, so two pods
  # never write the same shard folder.
  podReplacementPolicy: Failed
  podFailurePolicy:
    rules:
      # Exit 2 is bad input (the spec): retrying cannot help.
      - action: FailIndex
        onExitCodes:
          containerName: tvapf
          operator: In
          values: [2]
      # Eviction, preemption, node drain: retry without counting it.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  template:
    metadata:
      labels:
        app.kubernetes.io/name: tvapf
        app.kubernetes.io/component: sweep
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # Makes the claim writable by that group where the volume supports it.
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: tvapf
          image: tvapf-worker:latest
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "8"
            - name: SWEEP
              value: paper-001
            - name: SPEC
              value: /opt/tvapf/sweeps/paper.toml
            # Worker threads: the CPUs requested below, rounded up.
            - name: JOBS
              valueFrom:
                resourceFieldRef:
                  containerName: tvapf
                  resource: requests.cpu
                  divisor: "1"
          # JOB_COMPLETION_INDEX (0..N-1) is set by the Job controller in
          # every pod of an Indexed Job; Kubernetes expands $(VAR) here.
          args:
            - sweep
            - $(SPEC)
            - --out
            - /sweeps/$(SWEEP)/shard-$(JOB_COMPLETION_INDEX)
            - --shard
            - $(JOB_COMPLETION_INDEX)/$(SHARDS)
            - --jobs
            - $(JOBS)
            - --resume
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: sweeps
              mountPath: /sweeps
            - name: tmp
              mountPath: /tmp
            - name: spec
              mountPath: /etc/tvapf
              readOnly: true
      volumes:
        - name: sweeps
          persistentVolumeClaim:
            claimName: tvapf-sweeps
        - name: tmp
          emptyDir: {}
        # A spec that is not in the image, as /etc/tvapf/spec.toml:
        #   kubectl create configmap tvapf-sweep-spec --from-file=spec.toml=MY_SPEC.toml
        # Optional: without that ConfigMap the folder is empty. A spec read
        # from there that names scenarios by relative path finds them
        # relative to /etc/tvapf: name them as /opt/tvapf/scenarios/....
        - name: spec
          configMap:
            name: tvapf-sweep-spec
            optional: true
