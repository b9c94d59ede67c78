# Step 3 of 4: the transport, N pods, one per shard (an Indexed Job, as the light step).
# Reads the optics part and every light part, writes parts/<stem>/transport.<index>.part.
apiVersion: batch/v1
kind: Job
metadata:
  name: ${NAME}-transport
  labels: {app: clothbake, bake: ${NAME}, step: transport}
spec:
  completionMode: Indexed
  completions: ${N}
  parallelism: ${N}
  backoffLimit: ${N}
  template:
    metadata:
      labels: {app: clothbake, bake: ${NAME}, step: transport}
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
              # Every light part named: a missing one is an error naming it.
              set -- "$PARTS/optics.part"
              i=0
              while [ "$i" -lt "$N" ]; do set -- "$@" "$PARTS/light.$i.part"; i=$((i + 1)); done
              exec clothbake "$WEAVE" --step transport --shard "auto/$N" \
                --with "$@" -o "$PARTS/transport.$JOB_COMPLETION_INDEX.part"
          resources:
            requests: {cpu: "${CPU}", memory: "${MEM}Mi"}
            limits: {memory: "${MEM}Mi"}
          volumeMounts: [{name: bake, mountPath: /bake}]
      volumes:
        - name: bake
          persistentVolumeClaim: {claimName: ${CLAIM}}
