# A `fofpidctl sweep` split over a Kubernetes Indexed Job: pod i computes shard i of
# `completions`, writing to a shared volume; run the merge when the Job has completed:
#
#   kubectl apply -f deploy/k8s/sweep-indexed-job.yaml
#   kubectl wait --for=condition=complete job/fofpid-sweep --timeout=1h
#   fofpidctl sweep merge /sweeps/payload.shard-*.json --out /sweeps/payload   (on the volume)
#
# The image needs fofpidctl on its PATH (e.g. built from this repository with
# `cargo install --path client`). Keep SHARDS equal to `completions`, and the sweep's
# arguments identical across pods: the merge refuses shards of different sweeps. Each pod's
# log (`kubectl logs`) shows its progress: a line at once, then one every 10 s.
apiVersion: batch/v1
kind: Job
metadata:
  name: fofpid-sweep
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: fofpid:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec fofpidctl sweep --param payload --from -50 --to 100 --points 1024
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --threads 2
              --out "/sweeps/payload.shard-${JOB_COMPLETION_INDEX}"
          env:
            - name: SHARDS
              value: "8"
          resources:
            requests: { cpu: "2", memory: 512Mi }
            limits: { cpu: "2", memory: 1Gi }
          volumeMounts:
            - { name: sweeps, mountPath: /sweeps }
      volumes:
        - name: sweeps
          persistentVolumeClaim:
            claimName: fofpid-sweeps
