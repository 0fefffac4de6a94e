# The desired wiring of the simulated lab cell (config/topology-factory-in-a-box.yaml):
# every turntable side wired to what physically stands there. `make demo` runs the daemon
# on this file; edit a wire here (e.g. swap two plotters) and the daemon rewires live.
apiVersion: wired/v1
kind: WiringSpec
metadata:
  name: factory-in-a-box
  labels: {cell: factory-in-a-box}
servers:
  input1:     {endpoint: "opc.tcp://127.0.0.1:4840"}
  output1:    {endpoint: "opc.tcp://127.0.0.1:4841"}
  plotter1:   {endpoint: "opc.tcp://127.0.0.1:4842"}
  plotter2:   {endpoint: "opc.tcp://127.0.0.1:4843"}
  plotter3:   {endpoint: "opc.tcp://127.0.0.1:4844"}
  plotter4:   {endpoint: "opc.tcp://127.0.0.1:4845"}
  turntable1: {endpoint: "opc.tcp://127.0.0.1:4846"}
  turntable2: {endpoint: "opc.tcp://127.0.0.1:4847"}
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
  prune: true    # remove wires on these servers that this file does not name
  resync: 30s    # full re-discovery at least this often (changes are also pushed as events)
