# The default signature library: shipped with the package (simulator/data/library-default).
# Reviewable: every value here is an axis of the library or a model override; docs/library.md
# explains the window and the sampling.
name: default
description: >-
  Scales 0.25-3 mm x 50/100/150 mm, flats 30/60/90 mm and healthy wheels; 10-160 km/h;
  27/70/115 kN (empty to loaded wagon); R_W 0.44 and 0.48 m; impact over a sleeper, at a
  quarter bay and mid-bay; the scale paper's track (Appendix A).

# Overrides of the case, nested like `scalewatch simulate --print-params` (part of the model
# hash). A 30-sleeper track: the impact in bay 15, the sensors on sleepers 11-20, the track's
# ends at least 10 bays from any sensor.
model:
  track:
    n_sleepers: 30
  solver:
    dt: 2.0e-5          # the fast path's validated step (docs/validation.md, "The fast path")
# The contact is the simulator's default, the elastic half-space's non-Hertzian contact
# (contact.law: halfspace; docs/validation.md, "The contact law"), fitted once per defect.

speed_kmh: [10, 20, 40, 60, 80, 100, 120, 140, 160]   # passenger trains here run up to 160
load_kn: [27, 70, 115]
radius_m: [0.44, 0.48]
position: [0.0, 0.25, 0.5]    # fraction of the impact bay: over a sleeper, quarter bay, mid-bay

healthy: true
scale:
  height_mm: {start: 0.25, stop: 3.0, step: 0.25}
  length_mm: [50, 100, 150]
flat:
  length_mm: [30, 60, 90]
  shape: worn

signature:
  sensors_before: 4     # sleepers 11-14 before the impact bay's first sleeper (15)
  sensors_after: 5      # sleepers 16-20
  xi_start_m: -0.25     # wheel position window from the impact point
  xi_end_m: 1.25
  samples: 301          # 5 mm apart
  lead_in_m: 0.55       # the run starts max(0.55 m, 0.04 s x V) before the window
  lead_in_s: 0.04
  dtype: float16
