# /metrics (and /status, /healthz, /readyz) inside the cluster, for the ServiceMonitor.
apiVersion: v1
kind: Service
metadata:
  name: wired
  labels:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
  ports:
    - name: metrics
      port: 9464
      targetPort: metrics
      protocol: TCP
