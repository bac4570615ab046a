# A bop-infer dataset run as a Kubernetes Indexed Job: each pod does one shard (JOB_COMPLETION_INDEX) and writes
# shard_<I>.csv to a shared volume; `gigapose bop-merge` joins them afterwards (docs/CLUSTER.md).
# Assumes an image with the built repository at /opt/gigapose (e.g. FROM debian:bookworm; bash scripts/build.sh)
# and a ReadWriteMany volume "gigapose-data" holding the dataset, the detections and the output folder.
apiVersion: batch/v1
kind: Job
metadata:
  name: gigapose-bop-infer
spec:
  completionMode: Indexed
  completions: 8          # N shards
  parallelism: 8
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: bop-infer
          image: registry.example.org/gigapose:latest
          env:
            - name: SHARDS
              value: "8"
            - name: OMP_WAIT_POLICY
              value: passive
          command: ["/bin/sh", "-c"]
          args:
            - >-
              /opt/gigapose/build/gigapose bop-infer
              --dataset /data/lmo --detections /data/cnos_lmo.json
              --out /data/out/shard_${JOB_COMPLETION_INDEX}.csv --banks /data/out/banks_${JOB_COMPLETION_INDEX}
              --shard ${JOB_COMPLETION_INDEX}/${SHARDS} --refine 3 --hypotheses 5 --no-progress
          resources:
            requests: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: gigapose-data}
# Then, once every pod succeeded:
#   gigapose bop-merge --out /data/out/merged.csv /data/out/shard_*.csv
#   gigapose bop-eval --dataset /data/lmo --results /data/out/merged.csv
