# The spec of the cell (config/factory-in-a-box.yaml with the machines' plant addresses in
# place of 127.0.0.1; replace *.cell.example with yours). Edit it with `kubectl edit` or by
# re-applying: the kubelet swaps the mounted file (within about a minute) and the daemon's
# file watch rewires the cell; an invalid edit is rejected and the last good spec stays.
# Run `wired plan` on the new text first (docs/operations.md, "Rewire").
apiVersion: v1
kind: ConfigMap
metadata:
  name: wired-spec
  labels:
    app.kubernetes.io/name: wired
    app.kubernetes.io/instance: factory-in-a-box
data:
  wiring.yaml: |
    apiVersion: wired/v1
    kind: WiringSpec
    metadata:
      name: factory-in-a-box
      labels: {cell: factory-in-a-box}
    servers:
      input1:     {endpoint: "opc.tcp://input1.cell.example:4840"}
      output1:    {endpoint: "opc.tcp://output1.cell.example:4841"}
      plotter1:   {endpoint: "opc.tcp://plotter1.cell.example:4842"}
      plotter2:   {endpoint: "opc.tcp://plotter2.cell.example:4843"}
      plotter3:   {endpoint: "opc.tcp://plotter3.cell.example:4844"}
      plotter4:   {endpoint: "opc.tcp://plotter4.cell.example:4845"}
      turntable1: {endpoint: "opc.tcp://turntable1.cell.example:4846"}
      turntable2: {endpoint: "opc.tcp://turntable2.cell.example:4847"}
    wires:
      - {required: turntable1/WEST_CLIENT,  provided: input1/SyncServer}
      - {required: turntable1/NORTH_CLIENT, provided: plotter1/SyncServer}
      - {required: turntable1/SOUTH_CLIENT, provided: plotter2/SyncServer}
      - {required: turntable1/EAST_CLIENT,  provided: turntable2/WEST_SERVER}
      - {required: turntable2/WEST_CLIENT,  provided: turntable1/EAST_SERVER}
      - {required: turntable2/NORTH_CLIENT, provided: plotter3/SyncServer}
      - {required: turntable2/SOUTH_CLIENT, provided: plotter4/SyncServer}
      - {required: turntable2/EAST_CLIENT,  provided: output1/SyncServer}
    policy:
      prune: true
      resync: 30s
