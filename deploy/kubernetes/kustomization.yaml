# kubectl apply -k deploy/kubernetes   (one cell; an overlay per cell changes the names,
# app.kubernetes.io/instance and the spec in the ConfigMap)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: wired
resources:
  - namespace.yaml
  - configmap.yaml
  - pvc.yaml
  - deployment.yaml
  - service.yaml
  - servicemonitor.yaml
  - networkpolicy.yaml
images:
  - name: wired
    newTag: 0.1.0
