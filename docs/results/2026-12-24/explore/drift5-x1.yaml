# Exploration only: drift-5pct with filter_inflation 1.0 (the shipped profile: 1.5).
# The profile to plan for: 5% of distance, mostly a per-run scale error (wheel diameter, UMBmark's E_d).
name: drift-5pct-x1
source: "Create 3 user reports (~10 cm on a 1 m drive, ~20 cm on 2 m: plan for 5-10%); systematic share after UMBmark (Borenstein and Feng 1996)"
drift: 0.05
systematic_share: 0.75
turn_ratio: 0.5
heading_per_m_ratio: 0.2
filter_inflation: 1.0
