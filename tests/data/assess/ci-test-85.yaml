# The held-out CI test set (tests/test_assessment.py; benchmarks/evidence_sets.py): no choice
# was ever made looking at it. A generator train of three freight wagons at 85 km/h, off the
# test library's speed grid; loads, radii, orientations and defects drawn from the seed (half
# the wheels defective, scales 0.2-2.8 mm x 50-150 mm, some flats).
name: ci-test-85
description: Held-out CI test set, 3 freight wagons at 85 km/h, half the wheels defective.
seed: 42
speed: {speed_kmh: 85}
generator:
  seed: 42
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
