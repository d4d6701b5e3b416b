# A Kubernetes Indexed Job that runs one experiment in 8 shards. The image holds the
# repository at /repo with `target/release/xtask` built there (it finds
# data/experiments/ where it was built), the benchmarks under /bench, and a shared
# volume for the results. Merge and report afterwards from any pod or machine that
# mounts the volume:
#   xtask sweep merge dense --out /results/dense && xtask sweep report dense --out /results/dense
# A pod stopped early (eviction, deletion) loses only the run in progress: xtask, the
# container's first process, has no SIGTERM handler and so ignores the SIGTERM, and the
# SIGKILL after terminationGracePeriodSeconds leaves every recorded run whole. A failed
# pod is retried (backoffLimitPerIndex) and resumes its shard (docs/sweeps.md).
apiVersion: batch/v1
kind: Job
metadata:
  name: mapf-sweep-dense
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
          image: registry.example.org/mapf-solvers:latest
          workingDir: /repo
          command: ["/repo/target/release/xtask", "sweep", "run", "dense",
                    "--out", "/results/dense", "--bench-dir", "/bench"]
          env:
            # Kubernetes sets JOB_COMPLETION_INDEX; the shard count must be given.
            - name: JOB_COMPLETIONS
              value: "8"
          resources:
            requests: { cpu: "2", memory: 16Gi }
            limits: { cpu: "2", memory: 16Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
            - { name: bench, mountPath: /bench, readOnly: true }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: mapf-results }
        - name: bench
          persistentVolumeClaim: { claimName: movingai-benchmarks }
