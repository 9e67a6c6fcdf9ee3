# Joins the shards of a sweep on the claim tvapf-sweeps into
# /sweeps/$SWEEP/merged/{sweep.json,sweep.html}, the same (wall times aside)
# as an unsharded run. Apply it once the sweep Job completed:
#   kubectl wait --for=condition=complete --timeout=24h job/tvapf-sweep
#   kubectl apply -f deploy/k8s/merge-job.yaml
# env SHARDS and SWEEP must be the sweep Job's (validate.sh checks it); a
# missing shard-I folder fails the merge with exit 2.
apiVersion: batch/v1
kind: Job
metadata:
  name: tvapf-sweep-merge
  labels:
    app.kubernetes.io/name: tvapf
    app.kubernetes.io/component: merge
spec:
  completions: 1
  parallelism: 1
  backoffLimit: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: tvapf
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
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
          command: [/bin/sh, -c]
          # Plain sh. Kubernetes reads "$(NAME)" in args as a variable and "$$"
          # as a literal "$": "$$((" reaches the shell as "$((".
          args:
            - |
              set -eu
              out="/sweeps/$SWEEP"
              set --
              i=0
              while [ "$i" -lt "$SHARDS" ]; do
                if [ ! -d "$out/shard-$i" ]; then
                  echo "merge: $out/shard-$i is missing (shard $i of $SHARDS did not run)" >&2
                  exit 2
                fi
                set -- "$@" "$out/shard-$i"
                i=$$((i + 1))
              done
              echo "merge: $SHARDS shards into $out/merged" >&2
              exec tvapf sweep merge "$@" --out "$out/merged"
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 2Gi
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
      volumes:
        - name: sweeps
          persistentVolumeClaim:
            claimName: tvapf-sweeps
        - name: tmp
          emptyDir: {}
