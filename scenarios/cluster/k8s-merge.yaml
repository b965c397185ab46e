# The merge of the shards written by k8s-study.yaml, as a Job. Apply it once the study Job is
# complete:
#
#   kubectl wait --for=condition=complete --timeout=24h job/apf-study
#   kubectl apply -f k8s-merge.yaml
#   kubectl logs -f job/apf-study-merge             # the merged table
#
# It reads the parameters from the study's ConfigMap (apf-study-params) and writes OUT/all.
# `apf-arm merge` checks the shards itself: an incomplete or interrupted set is refused with
# exit code 2 and the shard it is missing, and nothing is written.
apiVersion: batch/v1
kind: Job
metadata:
  name: apf-study-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
      - name: merge
        image: registry.example.com/apf-arm:0.1.0
        envFrom: [{ configMapRef: { name: apf-study-params } }]
        resources:
          requests: { cpu: "1", memory: 1Gi }
        command: ["/bin/sh", "-c"]
        args:
        - |
          set -eu
          set --
          K=1
          while [ "$K" -le "$SHARDS" ]; do set -- "$@" "$OUT/shard-$K"; K=$((K + 1)); done
          exec apf-arm merge "$@" --out "$OUT/all"
        volumeMounts:
        - { name: results, mountPath: /results }
      volumes:
      - name: results
        persistentVolumeClaim: { claimName: study-results }
