# One daemon per cell. replicas: 1 and the Recreate strategy: the old Pod is gone before the
# new one starts, so two daemons never wire the same cell at once (a RollingUpdate would run
# both for a while, each undoing the other's calls). Active/standby with leader election
# (WIRED_HA_ETCD, docs/operations.md "High availability") needs an etcd for wired: the
# cluster's own is not for applications, and a restarted Pod is repair enough here.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: wired
  labels:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
    app.kubernetes.io/component: controller
spec:
  replicas: 1
  strategy:
    type: Recreate
  revisionHistoryLimit: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: wired
      app.kubernetes.io/instance: factory-in-a-box
  template:
    metadata:
      labels:
        app.kubernetes.io/name: wired
        app.kubernetes.io/instance: factory-in-a-box
        app.kubernetes.io/component: controller
    spec:
      # wired never talks to the Kubernetes API.
      automountServiceAccountToken: false
      enableServiceLinks: false
      # SIGTERM, then the call in flight finishes and sessions close (10 s at most).
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # The state volume is made writable for this group (restricted allows fsGroup).
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: wired
          image: wired:0.1.0
          imagePullPolicy: IfNotPresent
          # The image's ENTRYPOINT is wired; 0.0.0.0 so the kubelet's probes and Prometheus
          # reach the Pod IP.
          args:
            - run
            - /etc/wired/wiring.yaml
            - --host
            - 0.0.0.0
            - --port
            - "9464"
            - --log-format
            - json
            # What a down server had when last seen outlives a restart of the Pod.
            - --state-dir
            - /var/lib/wired
          env:
            # The names the page and API answer to beyond the Pod's IP (which the kubelet's
            # probes and Prometheus use): the Service's, and localhost for kubectl
            # port-forward. Another Host is refused (DNS rebinding); an Ingress's name goes
            # here too (docs/operations.md, "Allowed hosts").
            - name: WIRED_ALLOWED_HOSTS
              value: "wired,wired.wired.svc,wired.wired.svc.cluster.local,localhost"
          ports:
            - name: metrics
              containerPort: 9464
              protocol: TCP
          # Alive = the daemon's loop went round recently; restarting it helps then.
          livenessProbe:
            httpGet:
              path: /healthz
              port: metrics
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          # Ready = a valid spec and a first discovery done.
          readinessProbe:
            httpGet:
              path: /readyz
              port: metrics
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 50m
              memory: 96Mi
            limits:
              memory: 256Mi
          securityContext:
            runAsNonRoot: true
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: [ALL]
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            # The whole directory, never subPath: only then does a ConfigMap update reach
            # the running Pod (the kubelet swaps a symlink; the daemon's watch sees it).
            - name: spec
              mountPath: /etc/wired
              readOnly: true
            - name: tmp
              mountPath: /tmp
            - name: state
              mountPath: /var/lib/wired
      volumes:
        - name: spec
          configMap:
            name: wired-spec
            items:
              - key: wiring.yaml
                path: wiring.yaml
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
        # A claim, not an emptyDir: an emptyDir dies with the Pod, and a Pod replaced while a
        # turntable is down would forget that its plotter is taken (pvc.yaml).
        - name: state
          persistentVolumeClaim:
            claimName: wired-state
