# Prometheus for wired: scrape the daemon of each cell, evaluate the alert rules.
# Edge box: Prometheus beside the daemon scrapes 127.0.0.1:9464 (targets/wired.yml). Compose
# mounts deploy/container/prometheus-targets/ over targets/ instead. Kubernetes uses the
# ServiceMonitor in deploy/kubernetes/ rather than this file.
# Checked in CI by `promtool check config` (tests/deploy/test_prometheus.py).
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - rules/wired.rules.yml

# Where alerts go: point this at the plant's Alertmanager.
# alerting:
#   alertmanagers:
#     - static_configs:
#         - targets: ["alertmanager.example:9093"]

scrape_configs:
  - job_name: wired
    metrics_path: /metrics
    scrape_interval: 15s
    scrape_timeout: 5s
    # One file per cell (or one for all): a target and its cell label, read again on change.
    file_sd_configs:
      - files: ["targets/*.yml"]
    relabel_configs:
      # Every series carries a cell label, so the dashboard's $cell variable and the alert
      # texts always have one: a target listed without it is marked "unlabelled".
      - source_labels: [cell]
        regex: ""
        target_label: cell
        replacement: unlabelled
      # instance = the host, without the port every wired listens on anyway.
      - source_labels: [__address__]
        regex: "(.+):9464"
        target_label: instance
        replacement: "$1"
