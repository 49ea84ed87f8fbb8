# A well calibrated base on a smooth hard floor: 2% of distance (the simulator's former, kinder default).
name: drift-2pct
source: optimistic; the simulator's former default (2% per step, zero mean), now with its systematic part
drift: 0.02
systematic_share: 0.75
turn_ratio: 0.5
heading_per_m_ratio: 0.2
filter_inflation: 1.5
