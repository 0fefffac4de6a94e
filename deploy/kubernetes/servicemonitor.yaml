# Prometheus Operator: scrape the wired Service. The cell label comes from the Pod's
# app.kubernetes.io/instance label, as the static config's cell label on an edge box.
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: wired
  labels:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
spec:
  jobLabel: app.kubernetes.io/name
  selector:
    matchLabels:
      app.kubernetes.io/name: wired
      app.kubernetes.io/instance: factory-in-a-box
  namespaceSelector:
    matchNames: [wired]
  endpoints:
    - port: metrics
      path: /metrics
      interval: 15s
      scrapeTimeout: 5s
      relabelings:
        - sourceLabels: [__meta_kubernetes_pod_label_app_kubernetes_io_instance]
          targetLabel: cell
