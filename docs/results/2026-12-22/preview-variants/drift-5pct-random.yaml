name: drift-5pct-random
source: "diagnostic: drift-5pct with no per-run scale part (the filter carries no scale states)"
drift: 0.05
systematic_share: 0.0
turn_ratio: 0.5
heading_per_m_ratio: 0.2
filter_inflation: 1.5
