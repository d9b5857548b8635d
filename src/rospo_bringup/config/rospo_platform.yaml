# The ROSPO platform of the thesis (chapter 3): four tilting-rotor turrets.
platform:
  name: rospo
  thrust_coefficient: 1.6465e-05   # N per (rad/s)^2; 6.5e-4 N/Hz^2 in the thesis
  turrets: [turret_1, turret_2, turret_3, turret_4]
  servo_offsets: [0.0, 0.0, 0.0, 0.0]   # rad, added to the servo angle
  # For the bridge's MAVLink source (source:=mavlink): which ESC and servo channel drive each
  # turret, and the linear PWM calibration angle = (pwm - servo_pwm_zero) * servo_rad_per_us.
  mavlink:
    esc: [1, 2, 3, 4]
    servo_channel: [1, 2, 3, 4]
    servo_pwm_zero: [1500, 1500, 1500, 1500]
    servo_rad_per_us: [0.0062832, 0.0062832, 0.0062832, 0.0062832]
reference:          # for evaluation only: no estimator reads this
  mass: 5.35
  inertia: 0.6156
