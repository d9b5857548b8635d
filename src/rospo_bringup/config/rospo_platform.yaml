# The ROSPO platform of the thesis (chapter 3): four tilting-rotor turrets.
platform:
  name: rospo
  thrust_coefficient: 1.6465e-05   # N per (rad/s)^2; 6.5e-4 N/Hz^2 in the thesis
  turrets: [turret_1, turret_2, turret_3, turret_4]
  servo_offsets: [0.0, 0.0, 0.0, 0.0]   # rad, added to the servo angle
  # Limits of the way back (closed loop): the fastest a rotor may be told to spin, rad/s
  # (500 rad/s: 4.1 N per turret), and servo_range: [min, max] in rad if a servo cannot turn
  # all the way round (absent: it can).
  rotor_speed_max: 500.0
  # For the bridge's MAVLink source (source:=mavlink): which ESC and servo channel drive each
  # turret, and the linear PWM calibration angle = (pwm - servo_pwm_zero) * servo_rad_per_us.
  mavlink:
    esc: [1, 2, 3, 4]
    servo_channel: [1, 2, 3, 4]
    servo_pwm_zero: [1500, 1500, 1500, 1500]
    servo_rad_per_us: [0.0062832, 0.0062832, 0.0062832, 0.0062832]
    # Commands go back as RC_CHANNELS_OVERRIDE: servos on servo_channel, rotors on motor_channel
    # with PWM linear from motor_pwm_min (stopped) to motor_pwm_max (rotor_speed_max).
    motor_channel: [5, 6, 7, 8]
    motor_pwm_min: 1000
    motor_pwm_max: 2000
reference:          # for evaluation only: no estimator reads this
  mass: 5.35
  inertia: 0.6156
