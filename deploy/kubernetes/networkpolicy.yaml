# wired talks OPC UA to the cell's servers and answers scrapes; nothing else. Without user
# authentication on the servers, whoever reaches them can rewire the cell, so the daemon's
# own reach is kept to what it needs. Adjust the OPC UA ports to your cell.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: wired
  labels:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: wired
      app.kubernetes.io/instance: factory-in-a-box
  policyTypes: [Ingress, Egress]
  ingress:
    - ports:
        - port: metrics
          protocol: TCP
  egress:
    # The cell's OPC UA servers (factory-in-a-box: 4840-4847).
    - ports:
        - port: 4840
          endPort: 4847
          protocol: TCP
    # DNS, for the servers' names.
    - ports:
        - port: 53
          protocol: UDP
        - port: 53
          protocol: TCP
