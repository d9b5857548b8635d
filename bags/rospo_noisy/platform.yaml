platform:
  name: rospo_noisy
  thrust_coefficient: 1.646469234187989e-05
  turrets:
  - turret_1
  - turret_2
  - turret_3
  - turret_4
  servo_offsets:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
reference:
  mass: 5.35
  inertia: 0.6156
