# Grafana data source: the Prometheus of compose.yaml. The dashboard picks its data source
# with its $datasource variable, so a control-room Grafana with another Prometheus works too.
apiVersion: 1
datasources:
  - name: Prometheus
    uid: wired-prometheus
    type: prometheus
    access: proxy
    url: http://prometheus:9090
    isDefault: true
    editable: false
    jsonData:
      # As Prometheus' scrape_interval (deploy/prometheus/prometheus.yml): $__rate_interval
      # is then at least four scrapes.
      timeInterval: 15s
      httpMethod: POST
