# Issue 20, cause 1, the other way: a real track defect, a short dip in the left rail at 2.45 m
# (0.6 mm x 0.12 m: a battered weld or rail-surface defect), struck by every wheel, with two
# scaled wheels on that rail: axle 3's 1.2 mm scale strikes elsewhere, twice, one circumference
# apart (1.00 and 4.01 m); axle 2's 1.5 mm scale strikes at the dip itself (2.45 m), once in the
# zone (its other revolutions fall outside it).
name: dipped-weld-scales
description: One loaded freight wagon at 70 km/h over a short rail dip; one scale strikes elsewhere, one at the dip.
seed: 22
speed: {speed_kmh: 70}
station:
  track:
    dipped_welds:
      - {position_m: 2.45, rail: left, depth_mm: 0.6, length_m: 0.12}
train:
  train_id: SIM-WELD-SCALES
  vehicles:
    - type: freight
      load: loaded
      defects:
        - {axle: 3, side: left, type: scale, height_mm: 1.2, length_mm: 100, angle_deg: 6.28}
        - {axle: 2, side: left, type: scale, height_mm: 1.5, length_mm: 100, angle_deg: 85.67}
