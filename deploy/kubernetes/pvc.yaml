# The daemon's state directory (--state-dir /var/lib/wired): what each down server had when
# last seen, a few kilobytes. ReadWriteOnce suits the Deployment's one replica and Recreate
# strategy (the old Pod releases it before the new one mounts it). The cluster's default
# StorageClass provides it; set storageClassName for another.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: wired-state
  labels:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
    app.kubernetes.io/component: controller
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 64Mi
