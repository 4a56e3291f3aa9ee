# One machine: the server with metrics, and a Prometheus scraping it. Build the image first
# (deploy/build-image.sh, or `docker build -f deploy/Dockerfile -t mmt:latest .`), then
#   docker compose -f deploy/compose.yaml up -d
#   mmt mesh mouse.nii.gz --server localhost:50051 --surface mouse.vtu
services:
  mmt:
    image: localhost/mmt:latest
    command: ["--listen", "0.0.0.0:50051", "--metrics", "0.0.0.0:9464",
              "--workers", "2", "--max-queue", "16", "--max-voxels", "16777216",
              "--drain-timeout", "45"]
    ports:
      - "50051:50051"
      - "9464:9464"
    stop_signal: SIGTERM
    stop_grace_period: 60s
    read_only: true
    security_opt: ["no-new-privileges:true"]
    cap_drop: [ALL]
    deploy:
      resources:
        limits:
          memory: 7g  # 2 workers x 16.8M voxels x 175 B (deploy/kubernetes/mmt.yaml)
    restart: unless-stopped
    healthcheck:
      # The image's CLI asks the gRPC health service (exit 0 when SERVING).
      test: ["CMD", "/usr/local/bin/mmt", "health", "--server", "127.0.0.1:50051", "--service", "liveness"]
      interval: 30s
      timeout: 5s
      retries: 3
  prometheus:
    image: docker.io/prom/prometheus:latest
    command: ["--config.file=/etc/prometheus/prometheus.yml"]
    configs:
      - source: prometheus
        target: /etc/prometheus/prometheus.yml
    ports:
      - "9090:9090"
configs:
  prometheus:
    content: |
      scrape_configs:
        - job_name: mmt
          scrape_interval: 15s
          static_configs:
            - targets: ["mmt:9464"]
