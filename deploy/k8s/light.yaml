# Step 2 of 4: the light dependence, N pods, one per shard. An Indexed Job: Kubernetes sets
# JOB_COMPLETION_INDEX (0 to N-1) in each pod, and `--shard auto/N` reads it.
# Reads parts/<stem>/optics.part, writes parts/<stem>/light.<index>.part.
apiVersion: batch/v1
kind: Job
metadata:
  name: ${NAME}-light
  labels: {app: clothbake, bake: ${NAME}, step: light}
spec:
  completionMode: Indexed
  completions: ${N}
  parallelism: ${N}
  backoffLimit: ${N}
  template:
    metadata:
      labels: {app: clothbake, bake: ${NAME}, step: light}
    spec:
      restartPolicy: Never
      activeDeadlineSeconds: ${DEADLINE}
      containers:
        - name: clothbake
          image: ${IMAGE}
          env:
            - {name: N, value: "${N}"}
            - {name: WEAVE, value: "/bake/${WEAVE}"}
            - {name: PARTS, value: "/bake/parts/${STEM}"}
            - {name: RAYON_NUM_THREADS, value: "${CPU}"}
          command: [sh, -c]
          args:
            - |
              set -eu
              exec clothbake "$WEAVE" --step light --shard "auto/$N" \
                --with "$PARTS/optics.part" -o "$PARTS/light.$JOB_COMPLETION_INDEX.part"
          resources:
            requests: {cpu: "${CPU}", memory: "${MEM}Mi"}
            limits: {memory: "${MEM}Mi"}
          volumeMounts: [{name: bake, mountPath: /bake}]
      volumes:
        - name: bake
          persistentVolumeClaim: {claimName: ${CLAIM}}
