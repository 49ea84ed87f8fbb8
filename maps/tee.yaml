# A tee of halls on a 12 m / 8 m grid with a wing to the north-east: corridors of unequal lengths, two dead
# ends, one loop. NORTH is +y. Signs from `qrnav map layout maps/tee.yaml --stop G`; payloads repeat.
name: TEE
description: Seven intersections, a loop and a wing, stop at the wing's end.
frame: {id: map, north: "+y", east: "+x"}
arrival_sides: {NORTH: S, EAST: W, SOUTH: N, WEST: E}
node_radius_m: 1.8
stop_node: G
nodes:
  A: {centre: [0.00, 0.00], approach: {E: [1.40, 0.00], N: [0.00, 1.40]}}
  B: {centre: [12.00, 0.00], approach: {W: [10.60, 0.00], E: [13.40, 0.00], N: [12.00, 1.40]}}
  C: {centre: [20.00, 0.00], approach: {W: [18.60, 0.00]}}
  D: {centre: [0.00, 8.00], approach: {S: [0.00, 6.60], E: [1.40, 8.00]}}
  E: {centre: [12.00, 8.00], approach: {S: [12.00, 6.60], W: [10.60, 8.00], N: [12.00, 9.40]}}
  F: {centre: [12.00, 16.00], approach: {S: [12.00, 14.60], E: [13.40, 16.00]}}
  G: {centre: [24.00, 16.00], approach: {W: [22.60, 16.00]}}
adjacency:
  - [A, EAST, B]
  - [B, EAST, C]
  - [A, NORTH, D]
  - [B, NORTH, E]
  - [D, EAST, E]
  - [E, NORTH, F]
  - [F, EAST, G]
corridors:
  - {name: south, polygon: [[-1.2, -1.2], [21.2, -1.2], [21.2, 1.2], [-1.2, 1.2]]}
  - {name: west, polygon: [[-1.2, -1.2], [1.2, -1.2], [1.2, 9.2], [-1.2, 9.2]]}
  - {name: middle, polygon: [[-1.2, 6.8], [13.2, 6.8], [13.2, 9.2], [-1.2, 9.2]]}
  - {name: spine, polygon: [[10.8, -1.2], [13.2, -1.2], [13.2, 17.2], [10.8, 17.2]]}
  - {name: wing, polygon: [[10.8, 14.8], [25.2, 14.8], [25.2, 17.2], [10.8, 17.2]]}
signs:
- node: A
  side: N
  payload: LEFT
  pose: [0.7, -0.2, 113.63]
  size_m: 0.2
- node: A
  side: E
  payload: RIGHT
  pose: [-0.2, -0.7, 23.63]
  size_m: 0.2
- node: B
  side: W
  payload: LEFT
  pose: [12.2, 0.7, -156.37]
  size_m: 0.2
- node: B
  side: N
  payload: GOBACK
  pose: [12.7, -0.2, 113.63]
  size_m: 0.2
- node: B
  side: E
  payload: RIGHT
  pose: [11.8, -0.7, 23.63]
  size_m: 0.2
- node: C
  side: W
  payload: GOBACK
  pose: [20.2, 0.7, -156.37]
  size_m: 0.2
- node: D
  side: S
  payload: RIGHT
  pose: [-0.7, 8.2, -66.37]
  size_m: 0.2
- node: D
  side: E
  payload: GOBACK
  pose: [-0.2, 7.3, 23.63]
  size_m: 0.2
- node: E
  side: S
  payload: STRAIGHTON
  pose: [11.3, 8.2, -66.37]
  size_m: 0.2
- node: E
  side: W
  payload: LEFT
  pose: [12.2, 8.7, -156.37]
  size_m: 0.2
- node: E
  side: N
  payload: GOBACK
  pose: [12.7, 7.8, 113.63]
  size_m: 0.2
- node: F
  side: S
  payload: RIGHT
  pose: [11.3, 16.2, -66.37]
  size_m: 0.2
- node: F
  side: E
  payload: GOBACK
  pose: [11.8, 15.3, 23.63]
  size_m: 0.2
- node: G
  side: W
  payload: STOP
  pose: [24.2, 16.7, -156.37]
  size_m: 0.2
