# The shared folder of all sweeps: each pod of the sweep Job writes
# /sweeps/$SWEEP/shard-I, the merge Job reads them all and writes
# /sweeps/$SWEEP/merged. Pods on different nodes write at once, so the
# claim needs ReadWriteMany: a storage class backed by NFS, CephFS, or a
# cloud file service. Set storageClassName to one your cluster has (kubectl
# get storageclass); left out, the cluster's default class is used, which is
# often ReadWriteOnce only and then leaves the claim Pending.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: tvapf-sweeps
  labels:
    app.kubernetes.io/name: tvapf
spec:
  accessModes:
    - ReadWriteMany
  # storageClassName: nfs-client
  resources:
    requests:
      # Case files are small JSON; size the claim for the recordings kept
      # (--keep-recordings), if the image is built with them.
      storage: 20Gi
