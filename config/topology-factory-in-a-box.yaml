# The paper's lab cell ("Factory in a Box", section VI): two turntables side by side,
# turntable1's EAST side facing turntable2's WEST side, and six machines on the free sides.
# The layout is the physical truth; wires are not in this file (the cell starts unwired).
# `wired sim` listens on these ports (those of config/factory-in-a-box.yaml); tests and a
# second cell on one machine ask for `--ports ephemeral`, and the OS picks.
name: factory-in-a-box
host: 127.0.0.1

timing:            # seconds
  transfer: 0.05   # a pallet crossing between two machines
  rotate: 0.05     # a turntable turning to another side
  plot: 0.2        # a plotter drawing
  feed: 0.05       # the input station putting paper on a pallet
  count: 0.02      # the output station taking the paper off
  poll: 0.05       # how often a free turntable side reads its neighbour's State
  retry: 0.5       # pause of a turntable side after a fault
  reservation: 2.0 # how long a READY handover waits for its Start
  call_timeout: 3.0

machines:
  - {id: input1, kind: input_station, port: 4840}
  - {id: output1, kind: output_station, port: 4841}
  - {id: plotter1, kind: plotter, port: 4842}
  - {id: plotter2, kind: plotter, port: 4843}
  - {id: plotter3, kind: plotter, port: 4844}
  - {id: plotter4, kind: plotter, port: 4845}
  - {id: turntable1, kind: turntable, port: 4846}
  - {id: turntable2, kind: turntable, port: 4847}

layout:            # who stands at which side; a turntable neighbour is written turntableN/SIDE
  turntable1:
    WEST: input1
    NORTH: plotter1
    SOUTH: plotter2
    EAST: turntable2/WEST
  turntable2:
    WEST: turntable1/EAST
    NORTH: plotter3
    SOUTH: plotter4
    EAST: output1

routing:
  policy: round_robin
  plotters: [plotter1, plotter2, plotter3, plotter4]
