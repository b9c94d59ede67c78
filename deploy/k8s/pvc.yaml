# The shared volume of a bake: the weave files (copied in), the parts every step writes and
# reads, and the tables. Pods of one step run on several nodes at once, so it must be
# ReadWriteMany (NFS, CephFS, a cloud file store; set storageClassName to such a class).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: ${CLAIM}
  labels: {app: clothbake}
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: ${STORAGE}
