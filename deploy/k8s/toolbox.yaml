# A pod that mounts the shared volume at /bake, to copy weave files in and tables out:
#   kubectl cp testdata clothbake-toolbox:/bake/testdata
#   kubectl cp clothbake-toolbox:/bake/out/shard_04.ctab shard_04.ctab
apiVersion: v1
kind: Pod
metadata:
  name: clothbake-toolbox
  labels: {app: clothbake}
spec:
  containers:
    - name: toolbox
      image: busybox:1.36
      command: [sleep, infinity]
      volumeMounts: [{name: bake, mountPath: /bake}]
  volumes:
    - name: bake
      persistentVolumeClaim: {claimName: ${CLAIM}}
