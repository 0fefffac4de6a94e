# compose.yaml: the daemon shares the sim's network namespace; "daemon" is an alias of the
# sim service on the compose network (see compose.yaml).
- targets: ["daemon:9464"]
  labels:
    cell: factory-in-a-box
