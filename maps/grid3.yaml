# A 3x3 grid of corridors (10 m apart, 2.4 m wide) with a ring and a centre cross.
# NORTH is +y here (the DIEM map uses +x): a map declares its own frame.
# Signs route toward the corner C (a centre stop would make the layout 4-fold symmetric: never resolvable); payloads repeat, so one sighting is ambiguous.
name: GRID3
description: Nine intersections on a 10 m grid, stop at a corner.
frame: {id: map, north: "+y", east: "+x"}
arrival_sides: {NORTH: S, EAST: W, SOUTH: N, WEST: E}
node_radius_m: 1.8
stop_node: C
nodes:
  A: {centre: [0.00, 0.00], approach: {N: [0.00, 1.40], E: [1.40, 0.00]}}
  B: {centre: [10.00, 0.00], approach: {N: [10.00, 1.40], W: [8.60, 0.00], E: [11.40, 0.00]}}
  C: {centre: [20.00, 0.00], approach: {N: [20.00, 1.40], W: [18.60, 0.00]}}
  D: {centre: [0.00, 10.00], approach: {S: [0.00, 8.60], N: [0.00, 11.40], E: [1.40, 10.00]}}
  E: {centre: [10.00, 10.00], approach: {S: [10.00, 8.60], N: [10.00, 11.40], W: [8.60, 10.00], E: [11.40, 10.00]}}
  F: {centre: [20.00, 10.00], approach: {S: [20.00, 8.60], N: [20.00, 11.40], W: [18.60, 10.00]}}
  G: {centre: [0.00, 20.00], approach: {S: [0.00, 18.60], E: [1.40, 20.00]}}
  H: {centre: [10.00, 20.00], approach: {S: [10.00, 18.60], W: [8.60, 20.00], E: [11.40, 20.00]}}
  I: {centre: [20.00, 20.00], approach: {S: [20.00, 18.60], W: [18.60, 20.00]}}
adjacency:
  - [A, NORTH, D]
  - [A, EAST, B]
  - [B, NORTH, E]
  - [B, EAST, C]
  - [C, NORTH, F]
  - [D, NORTH, G]
  - [D, EAST, E]
  - [E, NORTH, H]
  - [E, EAST, F]
  - [F, NORTH, I]
  - [G, EAST, H]
  - [H, EAST, I]
corridors:
  - {name: row0, polygon: [[-1.2, -1.2], [21.2, -1.2], [21.2, 1.2], [-1.2, 1.2]]}
  - {name: col0, polygon: [[-1.2, -1.2], [1.2, -1.2], [1.2, 21.2], [-1.2, 21.2]]}
  - {name: row1, polygon: [[-1.2, 8.8], [21.2, 8.8], [21.2, 11.2], [-1.2, 11.2]]}
  - {name: col1, polygon: [[8.8, -1.2], [11.2, -1.2], [11.2, 21.2], [8.8, 21.2]]}
  - {name: row2, polygon: [[-1.2, 18.8], [21.2, 18.8], [21.2, 21.2], [-1.2, 21.2]]}
  - {name: col2, polygon: [[18.8, -1.2], [21.2, -1.2], [21.2, 21.2], [18.8, 21.2]]}
# from `qrnav map layout maps/grid3.yaml --stop C`
signs:
- node: A
  side: N
  payload: LEFT
  pose: [0.7, -0.2, 113.63]
  size_m: 0.2
- node: A
  side: E
  payload: GOBACK
  pose: [-0.2, -0.7, 23.63]
  size_m: 0.2
- node: B
  side: W
  payload: STRAIGHTON
  pose: [10.2, 0.7, -156.37]
  size_m: 0.2
- node: B
  side: N
  payload: LEFT
  pose: [10.7, -0.2, 113.63]
  size_m: 0.2
- node: B
  side: E
  payload: GOBACK
  pose: [9.8, -0.7, 23.63]
  size_m: 0.2
- node: C
  side: W
  payload: STOP
  pose: [20.2, 0.7, -156.37]
  size_m: 0.2
- node: C
  side: N
  payload: STOP
  pose: [20.7, -0.2, 113.63]
  size_m: 0.2
- node: D
  side: S
  payload: RIGHT
  pose: [-0.7, 10.2, -66.37]
  size_m: 0.2
- node: D
  side: N
  payload: STRAIGHTON
  pose: [0.7, 9.8, 113.63]
  size_m: 0.2
- node: D
  side: E
  payload: LEFT
  pose: [-0.2, 9.3, 23.63]
  size_m: 0.2
- node: E
  side: S
  payload: RIGHT
  pose: [9.3, 10.2, -66.37]
  size_m: 0.2
- node: E
  side: W
  payload: STRAIGHTON
  pose: [10.2, 10.7, -156.37]
  size_m: 0.2
- node: E
  side: N
  payload: STRAIGHTON
  pose: [10.7, 9.8, 113.63]
  size_m: 0.2
- node: E
  side: E
  payload: LEFT
  pose: [9.8, 9.3, 23.63]
  size_m: 0.2
- node: F
  side: S
  payload: GOBACK
  pose: [19.3, 10.2, -66.37]
  size_m: 0.2
- node: F
  side: W
  payload: RIGHT
  pose: [20.2, 10.7, -156.37]
  size_m: 0.2
- node: F
  side: N
  payload: STRAIGHTON
  pose: [20.7, 9.8, 113.63]
  size_m: 0.2
- node: G
  side: S
  payload: RIGHT
  pose: [-0.7, 20.2, -66.37]
  size_m: 0.2
- node: G
  side: E
  payload: LEFT
  pose: [-0.2, 19.3, 23.63]
  size_m: 0.2
- node: H
  side: S
  payload: RIGHT
  pose: [9.3, 20.2, -66.37]
  size_m: 0.2
- node: H
  side: W
  payload: STRAIGHTON
  pose: [10.2, 20.7, -156.37]
  size_m: 0.2
- node: H
  side: E
  payload: LEFT
  pose: [9.8, 19.3, 23.63]
  size_m: 0.2
- node: I
  side: S
  payload: GOBACK
  pose: [19.3, 20.2, -66.37]
  size_m: 0.2
- node: I
  side: W
  payload: RIGHT
  pose: [20.2, 20.7, -156.37]
  size_m: 0.2
