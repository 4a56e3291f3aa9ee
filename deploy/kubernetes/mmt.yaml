# mmt on Kubernetes (1.27+ for gRPC probes): kubectl apply -f deploy/kubernetes/mmt.yaml
# The image: deploy/build-image.sh, pushed to your registry (edit `image:` below).
#
# Sizing. A pod meshes --workers jobs at once and queues --max-queue more (queued jobs hold
# only their request). Memory per running job, server peak RSS measured by
# bench/service_bench.py on the mouse phantom at 256x192x256 (12.6 M voxels, air excluded): a
# streamed job (no smoothing, no simplification) holds only the slabs in flight and unsent
# blocks: 1 byte per voxel added for the surface, 3 for surface + volume (the idle process is
# ~46 MiB); a job with smoothing or simplification holds the whole surface and volume mesh and
# smoothing's working arrays: 144 bytes per voxel added (1.73 GiB peak = 148 B/voxel for
# surface + volume + 5 smoothing iterations, measured Dec 2026 with windowed-sinc smoothing,
# the default; of it the meshes are ~75 bytes per voxel, the rest smoothing's arrays). With 2
# workers and --max-voxels 16777216 (256^3) the worst case is 2 x 16.8M x 150 B = 5.0 GB; the
# 7 GiB limit is kept as headroom for other refinements (simplification, more iterations),
# whose peaks were not measured here. Scale --max-voxels, --workers and the
# limit together. CPU: each job uses --job-threads meshing threads.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mmt
  labels: {app.kubernetes.io/name: mmt}
spec:
  replicas: 2
  selector:
    matchLabels: {app.kubernetes.io/name: mmt}
  template:
    metadata:
      labels: {app.kubernetes.io/name: mmt}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      # SIGTERM drains: health turns NOT_SERVING (the pod leaves the Service), calls in flight
      # get --drain-timeout seconds, then the rest are cancelled. The grace period covers it.
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: mmt
          image: localhost/mmt:latest
          args: ["--listen", "0.0.0.0:50051", "--metrics", "0.0.0.0:9464",
                 "--workers", "2", "--job-threads", "2", "--max-queue", "8",
                 "--max-voxels", "16777216", "--drain-timeout", "45"]
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          resources:
            requests: {cpu: "4", memory: 4Gi}
            limits: {cpu: "4", memory: 7Gi}
          readinessProbe:
            grpc: {port: 50051, service: mmt.v1.MeshService}  # NOT_SERVING while draining
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc: {port: 50051, service: liveness}  # SERVING through the drain
            initialDelaySeconds: 5
            periodSeconds: 20
            failureThreshold: 3
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
---
# Headless: clients resolve every pod's address (dns:///mmt.NAMESPACE.svc:50051) and balance
# calls over them (gRPC keeps one long connection, so a ClusterIP would pin a client to one
# pod); `mmt mesh --server` and the Python client use gRPC's round_robin over the addresses.
apiVersion: v1
kind: Service
metadata:
  name: mmt
  labels: {app.kubernetes.io/name: mmt}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: mmt}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, appProtocol: grpc}
    - {name: metrics, port: 9464, targetPort: metrics}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: mmt
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: mmt}
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300  # jobs run for minutes; do not flap
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: mmt
spec:
  minAvailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: mmt}
