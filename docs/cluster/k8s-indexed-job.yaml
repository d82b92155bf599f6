# `reckon advise` as a Kubernetes Indexed Job: one pod per shard, JOB_COMPLETION_INDEX gives
# the index and --shards the count (keep it equal to `completions`). The parts land on a shared
# volume; merge them once the Job has completed:
#
#   kubectl apply -f docs/cluster/k8s-indexed-job.yaml
#   kubectl wait --for=condition=complete job/reckon-advise --timeout=24h
#   reckon merge /parts/part-*.json --json > answer.json   # in a pod that mounts the volume
#
# The image needs `reckon` on its PATH (pip install reckon, or the release binary). A pod
# that is retried rewrites its part file whole (written to a temporary, then renamed).
apiVersion: batch/v1
kind: Job
metadata:
  name: reckon-advise
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: advise
          image: python:3.11-slim
          env:
            - name: SHARDS
              value: "4"
            - name: PARTS
              value: /parts
            - name: REQUIRE
              value: "p95 drift at 60 s <= 5 m"
            - name: ADVISE_ARGS
              value: ""
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              RECKON="${RECKON:-reckon}"
              mkdir -p "$PARTS"
              "$RECKON" advise --require "$REQUIRE" $ADVISE_ARGS --shard auto --shards "$SHARDS" -o "$PARTS/part-{index}.json"
          resources:
            requests:
              cpu: "4"
          volumeMounts:
            - name: parts
              mountPath: /parts
      volumes:
        - name: parts
          persistentVolumeClaim:
            claimName: reckon-parts
