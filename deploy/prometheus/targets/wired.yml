# The daemon(s) this Prometheus scrapes, one entry per cell. On an edge box wired listens on
# 127.0.0.1:9464 only (see docs/operations.md, "Security").
- targets: ["127.0.0.1:9464"]
  labels:
    cell: factory-in-a-box
