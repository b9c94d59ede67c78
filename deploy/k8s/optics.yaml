# Step 1 of 4: the colour solve and F of the weave, one pod. Writes parts/<stem>/optics.part.
apiVersion: batch/v1
kind: Job
metadata:
  name: ${NAME}-optics
  labels: {app: clothbake, bake: ${NAME}, step: optics}
spec:
  backoffLimit: 2
  template:
    metadata:
      labels: {app: clothbake, bake: ${NAME}, step: optics}
    spec:
      restartPolicy: Never
      activeDeadlineSeconds: ${DEADLINE}
      containers:
        - name: clothbake
          image: ${IMAGE}
          env:
            - {name: WEAVE, value: "/bake/${WEAVE}"}
            - {name: PARTS, value: "/bake/parts/${STEM}"}
            - {name: RAYON_NUM_THREADS, value: "${CPU}"}
          command: [sh, -c]
          args:
            - |
              set -eu
              mkdir -p "$PARTS"
              exec clothbake "$WEAVE" --step optics -o "$PARTS/optics.part"
          resources:
            requests: {cpu: "${CPU}", memory: "${MEM}Mi"}
            limits: {memory: "${MEM}Mi"}
          volumeMounts: [{name: bake, mountPath: /bake}]
      volumes:
        - name: bake
          persistentVolumeClaim: {claimName: ${CLAIM}}
