# A tawdi reproduction on Kubernetes: an Indexed Job runs shard I of N of the
# job grid in pod I (JOB_COMPLETION_INDEX), every shard writes to a shared
# volume, and a second Job merges them once all N shard.json files are there.
#
#   kubectl apply -f examples/kubernetes/sweep-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/tawdi-merge
#   # the report: /results/excavation/merged on the tawdi-results volume
#
# Set N in three places (completions, parallelism ≤ N, and SHARDS of both
# jobs). The image is one with the `tawdi` binary on PATH (docs/reproduce.md
# says how to build one); the arguments after `reproduce` are the run's.
# Checked here: every object validates against the Kubernetes API schemas
# (check.mjs, kubernetes-models 5.1.0; kubectl's --dry-run=client needs an API
# server, which these machines do not have). Not run on a cluster.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: tawdi-results
spec:
  accessModes: ["ReadWriteMany"]  # every shard's pod writes, the merge reads
  resources:
    requests:
      storage: 2Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: tawdi-shards
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 2  # a failed shard is retried alone
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: tawdi:latest
          env:
            - name: SHARDS
              value: "4"
          command: ["sh", "-c"]
          args:
            - >-
              exec tawdi reproduce --task excavation --seeds 10
              --shard "$JOB_COMPLETION_INDEX/$SHARDS"
              --out "/results/excavation/shard-$JOB_COMPLETION_INDEX"
          resources:
            requests: {cpu: "1", memory: 1Gi}
            limits: {memory: 2Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: tawdi-results}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: tawdi-merge
spec:
  backoffLimit: 2
  activeDeadlineSeconds: 172800  # gives up after two days
  template:
    spec:
      restartPolicy: Never
      initContainers:
        # Kubernetes has no job dependencies: wait until every shard wrote
        # its shard.json (a shard that failed leaves shard.started instead).
        - name: wait-for-shards
          image: busybox:1.36
          env:
            - name: SHARDS
              value: "4"
          command: ["sh", "-c"]
          args:
            - >-
              until [ "$(ls /results/excavation/shard-*/shard.json 2>/dev/null | wc -l)" -ge "$SHARDS" ];
              do sleep 30; done
          volumeMounts:
            - {name: results, mountPath: /results}
      containers:
        - name: merge
          image: tawdi:latest
          command: ["sh", "-c"]
          args:
            - exec tawdi merge /results/excavation/shard-* --out /results/excavation/merged
          resources:
            requests: {cpu: "1", memory: 1Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: tawdi-results}
