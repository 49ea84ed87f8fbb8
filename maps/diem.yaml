# The DIEM building (University of Salerno): a ladder of two long corridors
# joined by five halls. Written for qrnav_prob from the facts of the original
# system: approach points as surveyed there, corridors read off its occupancy
# map (0.05 m/pixel), signs placed by `qrnav map layout` routing toward G.
name: DIEM
description: Two parallel corridors (top y~0, bottom y~-9.5) joined by five halls.
frame:
  id: map
  north: "+x"
  east: "-y"
# where a robot stops when it arrives with each heading
arrival_sides: {NORTH: DOWN, EAST: SX, SOUTH: UP, WEST: DX}
# a pose within this distance of a node centre is "at" that node
node_radius_m: 3.6
stop_node: G
nodes:
  A: {centre: [-23.75, 0.35], approach: {UP: [-20.50, 0.30], DX: [-23.92, -0.82]}}
  B: {centre: [-23.75, -8.97], approach: {UP: [-20.80, -8.94], SX: [-23.99, -7.58]}}
  C: {centre: [-3.35, 0.05], approach: {UP: [0.05, -0.03], DX: [-2.99, -1.33], DOWN: [-6.14, 0.04]}}
  D: {centre: [-3.35, -9.60], approach: {UP: [-0.42, -9.86], SX: [-3.37, -8.50], DOWN: [-6.38, -9.59]}}
  E: {centre: [17.20, -0.45], approach: {UP: [20.40, -0.50], DX: [17.30, -2.01], DOWN: [14.30, -0.50]}}
  F: {centre: [17.20, -9.90], approach: {UP: [20.20, -10.20], SX: [17.20, -8.58], DOWN: [14.10, -10.10]}}
  G: {centre: [37.65, -1.00], approach: {UP: [41.10, -1.08], DX: [37.90, -2.30], DOWN: [34.90, -0.95]}}
  H: {centre: [37.65, -10.60], approach: {UP: [40.40, -10.80], SX: [37.40, -9.47], DOWN: [34.60, -10.40]}}
  I: {centre: [58.30, -1.80], approach: {DX: [58.40, -3.60], DOWN: [55.40, -2.04]}}
  L: {centre: [58.30, -11.20], approach: {SX: [58.00, -10.20], DOWN: [55.10, -11.40]}}
# each edge once: [from, heading from->to, to]; the reverse is implied
adjacency:
  - [A, NORTH, C]
  - [C, NORTH, E]
  - [E, NORTH, G]
  - [G, NORTH, I]
  - [B, NORTH, D]
  - [D, NORTH, F]
  - [F, NORTH, H]
  - [H, NORTH, L]
  - [A, EAST, B]
  - [C, EAST, D]
  - [E, EAST, F]
  - [G, EAST, H]
  - [I, EAST, L]
corridors:
  - name: hall_A
    polygon:
    - [-26.6, -10.8]
    - [-20.9, -10.8]
    - [-20.9, 1.1]
    - [-26.6, 1.1]
  - name: hall_C
    polygon:
    - [-6.2, -10.5]
    - [-0.5, -10.5]
    - [-0.5, 0.9]
    - [-6.2, 0.9]
  - name: hall_E
    polygon:
    - [14.4, -10.7]
    - [20.0, -10.7]
    - [20.0, 0.4]
    - [14.4, 0.4]
  - name: hall_G
    polygon:
    - [34.8, -11.6]
    - [40.5, -11.6]
    - [40.5, -0.1]
    - [34.8, -0.1]
  - name: hall_I
    polygon:
    - [55.4, -11.9]
    - [61.2, -11.9]
    - [61.2, -0.8]
    - [55.4, -0.8]
  - name: corridor_AC
    polygon:
    - [-21.3, -0.49]
    - [-5.7, -0.66]
    - [-5.7, 0.85]
    - [-21.3, 1.24]
  - name: corridor_CE
    polygon:
    - [-1.0, -0.98]
    - [14.9, -1.24]
    - [14.9, 0.52]
    - [-1.0, 1.01]
  - name: corridor_EG
    polygon:
    - [19.5, -1.38]
    - [35.3, -1.65]
    - [35.3, -0.29]
    - [19.5, 0.4]
  - name: corridor_GI
    polygon:
    - [40.0, -1.87]
    - [55.9, -2.18]
    - [55.9, -0.87]
    - [40.0, -0.19]
  - name: corridor_BD
    polygon:
    - [-21.3, -9.62]
    - [-5.7, -10.37]
    - [-5.7, -7.88]
    - [-21.3, -8.31]
  - name: corridor_DF
    polygon:
    - [-1.0, -10.59]
    - [14.9, -10.67]
    - [14.9, -8.94]
    - [-1.0, -8.7]
  - name: corridor_FH
    polygon:
    - [19.5, -10.22]
    - [35.3, -11.79]
    - [35.3, -9.7]
    - [19.5, -9.23]
  - name: corridor_HL
    polygon:
    - [40.0, -11.95]
    - [55.9, -11.98]
    - [55.9, -10.42]
    - [40.0, -10.01]
  
# one sign per arrival side, routing toward G (from `qrnav map layout maps/diem.yaml --stop G`)
signs:
- node: A
  side: UP
  payload: GOBACK
  pose: [-22.1, -0.4, 23.63]
  size_m: 0.2
- node: A
  side: DX
  payload: RIGHT
  pose: [-24.62, 0.78, -66.37]
  size_m: 0.2
- node: B
  side: SX
  payload: LEFT
  pose: [-23.29, -9.18, 113.63]
  size_m: 0.2
- node: B
  side: UP
  payload: RIGHT
  pose: [-22.4, -9.64, 23.63]
  size_m: 0.2
- node: C
  side: DOWN
  payload: STRAIGHTON
  pose: [-4.54, -0.66, 156.37]
  size_m: 0.2
- node: C
  side: UP
  payload: GOBACK
  pose: [-1.55, -0.73, 23.63]
  size_m: 0.2
- node: C
  side: DX
  payload: RIGHT
  pose: [-3.69, 0.27, -66.37]
  size_m: 0.2
- node: D
  side: DOWN
  payload: STRAIGHTON
  pose: [-4.78, -8.89, -156.37]
  size_m: 0.2
- node: D
  side: SX
  payload: LEFT
  pose: [-2.67, -10.1, 113.63]
  size_m: 0.2
- node: D
  side: UP
  payload: RIGHT
  pose: [-2.02, -9.16, -23.63]
  size_m: 0.2
- node: E
  side: DOWN
  payload: STRAIGHTON
  pose: [15.9, -1.2, 156.37]
  size_m: 0.2
- node: E
  side: UP
  payload: GOBACK
  pose: [18.8, -1.2, 23.63]
  size_m: 0.2
- node: E
  side: DX
  payload: RIGHT
  pose: [16.6, -0.41, -66.37]
  size_m: 0.2
- node: F
  side: DOWN
  payload: STRAIGHTON
  pose: [15.7, -9.4, -156.37]
  size_m: 0.2
- node: F
  side: SX
  payload: LEFT
  pose: [17.9, -10.18, 113.63]
  size_m: 0.2
- node: F
  side: UP
  payload: RIGHT
  pose: [18.6, -9.5, -23.63]
  size_m: 0.2
- node: G
  side: DOWN
  payload: STOP
  pose: [36.5, -1.65, 156.37]
  size_m: 0.2
- node: G
  side: UP
  payload: STOP
  pose: [39.5, -1.78, 23.63]
  size_m: 0.2
- node: G
  side: DX
  payload: STOP
  pose: [37.2, -0.7, -66.37]
  size_m: 0.2
- node: H
  side: DOWN
  payload: LEFT
  pose: [36.2, -9.7, -156.37]
  size_m: 0.2
- node: H
  side: SX
  payload: GOBACK
  pose: [38.1, -11.07, 113.63]
  size_m: 0.2
- node: H
  side: UP
  payload: RIGHT
  pose: [38.8, -10.1, -23.63]
  size_m: 0.2
- node: I
  side: DOWN
  payload: GOBACK
  pose: [57.0, -1.34, -156.37]
  size_m: 0.2
- node: I
  side: DX
  payload: LEFT
  pose: [57.7, -2.0, -66.37]
  size_m: 0.2
- node: L
  side: DOWN
  payload: LEFT
  pose: [56.7, -10.7, -156.37]
  size_m: 0.2
- node: L
  side: SX
  payload: RIGHT
  pose: [58.7, -11.8, 113.63]
  size_m: 0.2
