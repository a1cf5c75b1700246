# `cargo xtask reproduce` as a Kubernetes Indexed Job: completion index I of
# N flies shard I/N of the (variant, run) pairs into a shared volume, and a
# merge Job builds the tables, figures and results.json from all N partials
# (byte for byte an unsharded run's). One file, one `kubectl apply`:
#
#   docker build -f deploy/k8s/Dockerfile -t beenav-xtask .   (push it where the cluster pulls from)
#   kubectl apply -f deploy/k8s/reproduce-job.yaml
#   kubectl wait --for=condition=complete --timeout=2h job/beenav-reproduce-merge
#   kubectl logs job/beenav-reproduce-merge
#
# N is `completions` below and SHARDS in both Jobs (keep the three equal).
# The volume must be ReadWriteMany (NFS, CephFS, EFS, …) when the pods land
# on several nodes. The merge Job waits (init container) until all N
# partials exist — each is written atomically, so present means complete —
# and gives up after activeDeadlineSeconds. Results: /sweep/results on the
# volume; `kubectl cp` them out through any pod that mounts it.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: beenav-sweep
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 2Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: beenav-reproduce
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2 # Kubernetes ≥ 1.29; older: backoffLimit
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: beenav-xtask:latest
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "8"
            - name: RUNS_PER_VARIANT
              value: "100"
            # JOB_COMPLETION_INDEX (0..N-1) is set by Kubernetes in Indexed mode
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec xtask reproduce --shard "$JOB_COMPLETION_INDEX/$SHARDS"
              --runs "$RUNS_PER_VARIANT" --threads 2 --out /sweep/partials
          resources:
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 2Gi}
          volumeMounts:
            - {name: sweep, mountPath: /sweep}
      volumes:
        - name: sweep
          persistentVolumeClaim: {claimName: beenav-sweep}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: beenav-reproduce-merge
spec:
  backoffLimit: 1
  activeDeadlineSeconds: 14400
  template:
    spec:
      restartPolicy: Never
      initContainers:
        - name: wait-for-shards
          image: beenav-xtask:latest
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "8"
          command: ["/bin/sh", "-c"]
          args:
            - >-
              until [ "$(ls /sweep/partials/partial-*-of-"$SHARDS".json 2>/dev/null | wc -l)" -ge "$SHARDS" ];
              do echo "waiting: $(ls /sweep/partials 2>/dev/null | grep -c '^partial-') of $SHARDS partials"; sleep 15; done
          volumeMounts:
            - {name: sweep, mountPath: /sweep}
      containers:
        - name: merge
          image: beenav-xtask:latest
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "-c"]
          args:
            - >-
              xtask merge --out /sweep/results /sweep/partials &&
              xtask check-reproduce /sweep/results
          resources:
            requests: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: sweep, mountPath: /sweep}
      volumes:
        - name: sweep
          persistentVolumeClaim: {claimName: beenav-sweep}
