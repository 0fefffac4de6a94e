# The whole picture on one machine: the simulated cell, wired, Prometheus and Grafana.
#   docker compose -f deploy/container/compose.yaml up --build
# then Grafana on http://127.0.0.1:3000 (dashboard "wired: cell wiring"), Prometheus on
# http://127.0.0.1:9090 (alerts), wired on http://127.0.0.1:9464/status. Edit
# config/factory-in-a-box.yaml (e.g. swap two plotters) and watch the daemon rewire the cell.
# Every port is published on 127.0.0.1 only. Checked in CI without an engine:
# `docker-compose config` where installed, and tests/deploy/test_container.py.

x-wired-image: &wired-image
  image: wired:0.1.0
  build:
    context: ../..
    dockerfile: deploy/container/Containerfile

# wired writes nothing but what Python puts in /tmp and the daemon's memory of down servers
# (the wired-state volume): a read-only root, no capabilities.
x-hardening: &hardening
  read_only: true
  tmpfs: [/tmp]
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]

services:
  # The paper's lab cell: eight OPC UA servers on ports 4840-4847 of 127.0.0.1, as in the
  # spec. Their addresses are loopback ones, so the daemon joins this network namespace.
  sim:
    <<: [*wired-image, *hardening]
    command:
      - sim
      - /usr/share/wired/config/topology-factory-in-a-box.yaml
      - --ports
      - fixed
    init: true
    restart: unless-stopped
    networks:
      default:
        # Prometheus scrapes the daemon as daemon:9464 (it lives in this namespace).
        aliases: [daemon]
    ports:
      # wired's /metrics, /status and probes (the daemon shares this network namespace).
      - "127.0.0.1:9464:9464"
    healthcheck:
      # The last server of the cell accepts connections: the cell is up.
      test:
        - CMD
        - python
        - -c
        - "import socket; socket.create_connection(('127.0.0.1', 4847), timeout=2).close()"
      interval: 5s
      timeout: 3s
      retries: 10
      start_period: 10s

  daemon:
    <<: [*wired-image, *hardening]
    command:
      - run
      - /etc/wired/factory-in-a-box.yaml
      # 0.0.0.0 inside the namespace only: published above on 127.0.0.1.
      - --host
      - 0.0.0.0
      - --port
      - "9464"
      - --log-format
      - json
      - --state-dir
      - /var/lib/wired
    network_mode: "service:sim"
    # Active/standby (docs/operations.md, "High availability"): set WIRED_HA_ETCD to the etcd
    # members' client URLs; empty, the daemon runs alone and needs no etcd.
    environment:
      # The names the page and API answer to (another Host is refused: DNS rebinding). The
      # browser on this machine says 127.0.0.1 or localhost (published port), Prometheus
      # says daemon; the connection reaches the container's own address, not those.
      WIRED_ALLOWED_HOSTS: ${WIRED_ALLOWED_HOSTS:-127.0.0.1,localhost,daemon}
      WIRED_HA_ETCD: ${WIRED_HA_ETCD:-}
      WIRED_HA_ID: ${WIRED_HA_ID:-}
      WIRED_HA_LEASE: ${WIRED_HA_LEASE:-5s}
    depends_on:
      sim:
        condition: service_healthy
    volumes:
      # The directory, not the file: an editor that replaces the file (new inode) is still
      # seen by the daemon's file watch through a directory mount.
      - ../../config:/etc/wired:ro
      # What a down server had when last seen, kept across a restart or re-creation.
      - wired-state:/var/lib/wired
    restart: unless-stopped
    stop_signal: SIGTERM
    stop_grace_period: 15s
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:9464/healthz', timeout=3)"
      interval: 15s
      timeout: 5s
      retries: 3
      start_period: 30s

  prometheus:
    image: prom/prometheus:v2.53.4
    <<: *hardening
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.path=/prometheus
      - --storage.tsdb.retention.time=15d
    depends_on:
      - daemon
    volumes:
      - ../prometheus/prometheus.yml:/etc/prometheus/prometheus.yml:ro
      - ../prometheus/rules:/etc/prometheus/rules:ro
      # Compose's targets (daemon:9464) instead of the edge box's (127.0.0.1:9464).
      - ./prometheus-targets:/etc/prometheus/targets:ro
      - prometheus-data:/prometheus
    ports:
      - "127.0.0.1:9090:9090"
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:9090/-/ready"]
      interval: 15s
      timeout: 5s
      retries: 3

  grafana:
    image: grafana/grafana-oss:11.6.0
    # Not read-only: Grafana writes beside its data (plugins, logs, sessions) in the image.
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    depends_on:
      - prometheus
    environment:
      # Read-only anonymous viewers on 127.0.0.1; log in as admin to change anything.
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/wired/wired.json
      GF_ANALYTICS_REPORTING_ENABLED: "false"
      GF_ANALYTICS_CHECK_FOR_UPDATES: "false"
    volumes:
      - ../grafana/provisioning/datasources:/etc/grafana/provisioning/datasources:ro
      - ../grafana/provisioning/dashboards:/etc/grafana/provisioning/dashboards:ro
      - ../grafana/dashboards:/var/lib/grafana/dashboards/wired:ro
      - grafana-data:/var/lib/grafana
    ports:
      - "127.0.0.1:3000:3000"
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:3000/api/health"]
      interval: 15s
      timeout: 5s
      retries: 3

volumes:
  wired-state: {}
  prometheus-data: {}
  grafana-data: {}
