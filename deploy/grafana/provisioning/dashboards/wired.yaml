# Grafana dashboard provider: loads every JSON dashboard in the folder below at start and
# again when it changes. compose.yaml mounts deploy/grafana/dashboards/ there.
apiVersion: 1
providers:
  - name: wired
    orgId: 1
    folder: wired
    folderUid: wired
    type: file
    disableDeletion: true
    # Edits in the UI are not saved back: the JSON in the repository is the dashboard.
    allowUiUpdates: false
    updateIntervalSeconds: 30
    options:
      path: /var/lib/grafana/dashboards/wired
      foldersFromFilesStructure: false
