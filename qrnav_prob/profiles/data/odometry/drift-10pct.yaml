# The worst case users report: 10 cm of error on a 1 m drive.
name: drift-10pct
source: "Create 3 user reports: ~10 cm of error on a 1 m drive (worn wheels, carpet)"
drift: 0.10
systematic_share: 0.75
turn_ratio: 0.5
heading_per_m_ratio: 0.2
filter_inflation: 1.5
