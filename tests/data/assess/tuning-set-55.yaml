# The tuning set (benchmarks/evidence_sets.py): a generator train of three freight wagons
# at 55 km/h, off the test library's speed grid; loads, radii, orientations and defects drawn
# from the seed (half the wheels defective, scales 0.2-2.8 mm x 50-150 mm, some flats).
name: tuning-set-55
description: Tuning set (correlation_s, model errors, residual threshold were set on it), 3 freight wagons at 55 km/h, half the wheels defective.
seed: 14
speed: {speed_kmh: 55}
generator:
  seed: 14
  locomotives: 0
  wagons: 3
  wagon_type: freight
  wheel_load_kn: [30, 115]
  wheel_radius_m: [0.44, 0.479]
  orientation: random
  defect_fraction: 0.5
  flat_fraction: 0.15
  scale_height_mm: [0.2, 2.8]
  scale_length_mm: [50, 150]
  flat_length_mm: [30, 80]
