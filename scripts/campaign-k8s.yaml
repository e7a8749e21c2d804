# A campaign as a Kubernetes Indexed Job: 8 pods, pod K runs the variants whose index is
# K modulo 8 (dexplan reads JOB_COMPLETION_INDEX, --shards gives the count), all writing into
# one shared volume; a pod that is restarted resumes its shard.
# Apply:   kubectl apply -f scripts/campaign-k8s.yaml
# Report:  dexplan merge /results/table2 --out /results/table2   (in any pod with the volume)
# The image is one you build with dexplan in /usr/local/bin and this repository in /dexplan.
apiVersion: batch/v1
kind: Job
metadata:
  name: dexplan-campaign-table2
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: dexplan
          image: dexplan:latest
          workingDir: /dexplan
          command: ["dexplan", "campaign", "scenarios/campaigns/table2.toml",
                    "--out", "/results/table2", "--shards", "8", "--threads", "2"]
          resources:
            requests: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: dexplan-results}
