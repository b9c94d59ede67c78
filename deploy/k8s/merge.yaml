# Step 4 of 4: the table from the optics part and every transport part, one pod.
# Writes out/<stem>.ctab: the bytes a one-machine `clothbake WEAVE -o OUT.ctab` writes.
apiVersion: batch/v1
kind: Job
metadata:
  name: ${NAME}-merge
  labels: {app: clothbake, bake: ${NAME}, step: merge}
spec:
  backoffLimit: 2
  template:
    metadata:
      labels: {app: clothbake, bake: ${NAME}, step: merge}
    spec:
      restartPolicy: Never
      activeDeadlineSeconds: ${DEADLINE}
      containers:
        - name: clothbake
          image: ${IMAGE}
          env:
            - {name: N, value: "${N}"}
            - {name: PARTS, value: "/bake/parts/${STEM}"}
            - {name: TABLE, value: "/bake/out/${STEM}.ctab"}
          command: [sh, -c]
          args:
            - |
              set -eu
              set -- "$PARTS/optics.part"
              i=0
              while [ "$i" -lt "$N" ]; do set -- "$@" "$PARTS/transport.$i.part"; i=$((i + 1)); done
              mkdir -p "${TABLE%/*}"
              exec clothbake merge "$@" -o "$TABLE"
          resources:
            requests: {cpu: "1", memory: "${MEM}Mi"}
            limits: {memory: "${MEM}Mi"}
          volumeMounts: [{name: bake, mountPath: /bake}]
      volumes:
        - name: bake
          persistentVolumeClaim: {claimName: ${CLAIM}}
