# Issue 20, cause 1: three scaled wheels of one rail of a one-wagon pass whose strikes land
# within 0.1 m of each other, at two places one wheel circumference apart (a wheel's signature,
# not the track's). Angles set so that axles 1, 2 and 4 (left) strike at 0.90 / 0.95 / 1.00 m
# and again one circumference (3.007 m) later.
name: three-scales-one-rail
description: One loaded freight wagon at 70 km/h; three left wheels with scales striking together twice.
seed: 24
speed: {speed_kmh: 70}
train:
  train_id: SIM-THREE-SCALES
  vehicles:
    - type: freight
      load: loaded
      defects:
        - {axle: 1, side: left, type: scale, height_mm: 1.3, length_mm: 100, angle_deg: 38.56}
        - {axle: 2, side: left, type: scale, height_mm: 2.0, length_mm: 100, angle_deg: 266.06}
        - {axle: 4, side: left, type: scale, height_mm: 1.6, length_mm: 100, angle_deg: 227.8}
