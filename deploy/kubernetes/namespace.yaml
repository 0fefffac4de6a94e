# The namespace enforces the "restricted" Pod Security Standard: the API server itself
# refuses a wired Pod that loses any of its securityContext settings.
apiVersion: v1
kind: Namespace
metadata:
  name: wired
  labels:
    app.kubernetes.io/name: wired
    pod-security.kubernetes.io/enforce: restricted
    pod-security.kubernetes.io/enforce-version: latest
    pod-security.kubernetes.io/warn: restricted
    pod-security.kubernetes.io/audit: restricted
