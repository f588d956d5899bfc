# Issue 20, cause 2: bogie-mates (axles 1.85 m apart) whose strikes overlap in time. The leading
# wheel of each pair strikes once in the zone (2.45 m, its other revolutions outside); the
# trailing one strikes delta ms later (at 2.45 - 1.85 + v delta m) and again one circumference on.
#   bogie 1 left:  axle 1 scale 1.41 mm, axle 2 scale 2.6 mm, delta 2 ms
#   bogie 1 right: axle 1 worn flat 80 mm, axle 2 scale 2.0 mm, delta 4 ms
#   bogie 2 left:  axle 3 scale 0.8 mm, axle 4 scale 1.8 mm, delta 0 ms
#   bogie 2 right: axle 3 worn flat 60 mm, axle 4 scale 2.4 mm, delta 5 ms
name: bogie-mates-overlap
description: One loaded freight wagon at 70 km/h; bogie-mates strike within 0-5 ms of each other.
seed: 23
speed: {speed_kmh: 70}
train:
  train_id: SIM-OVERLAP
  vehicles:
    - type: freight
      load: loaded
      defects:
        - {axle: 1, side: left, type: scale, height_mm: 1.41, length_mm: 100, angle_deg: 224.15}
        - {axle: 2, side: left, type: scale, height_mm: 2.6, length_mm: 100, angle_deg: 228.81}
        - {axle: 1, side: right, type: flat, length_mm: 80, angle_deg: 224.15}
        - {axle: 2, side: right, type: scale, height_mm: 2.0, length_mm: 100, angle_deg: 233.47}
        - {axle: 3, side: left, type: scale, height_mm: 0.8, length_mm: 100, angle_deg: 179.91}
        - {axle: 4, side: left, type: scale, height_mm: 1.8, length_mm: 100, angle_deg: 179.91}
        - {axle: 3, side: right, type: flat, length_mm: 60, angle_deg: 179.91}
        - {axle: 4, side: right, type: scale, height_mm: 2.4, length_mm: 100, angle_deg: 191.55}
