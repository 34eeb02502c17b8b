# spidercal profile (format 1). Units: cm, rad (expressions allowed: 0.25pi, 45deg, 20mm),
# pulses in µs, speeds in rad/s. Check it with `spidercal validate FILE`.
spidercal: 1                       # file-format version
name: komaromi-2022
description: |
  The thesis robot: Komáromi Sándor, "ROS alapú pókszerű robot fejlesztése",
  BME VIK 2022. Geometry (table 1, with the RB and LF rows moved into their
  own quadrants), joint zeros (table 3), directions (table 4), assembly
  offsets (table 5) and limits (table 6) exactly as the thesis writes them; a
  limit left out is the servo's usable edge, q = assembly_offset ± 0.34pi.

  Chosen here, because the thesis gives no numbers (check: spidercal reach):
  - body height 6 cm and step height 2 cm: a 2 cm lift clears small obstacles
    and keeps the knees away from their limits over the whole swing.
  - sector r 8.8 to 15.8 cm (r_off 8.8, r_reach 7.0): at that height and lift
    all four legs serve r from 7.80 to 19.22 cm within their limits (LB's inner
    edge, with its tighter knee limit, and LF's outer edge bound it), but the
    outer part costs torque: a planted foot at r carries its share of the
    weight on a femur lever of about r - 3.2 cm. With the sector at 9-18 cm
    walks asked the femurs for 106-118 % of their stall torque; at 8.8-15.8
    every walk plans under max_load 95 %, and the inner edge keeps LB's knee
    5 degrees from its limit for calibration drift.
  - centre of mass (0, 3, -1.5): the battery sits behind the middle (thesis
    §2.3, §7); 1.5 cm back and 3 cm above the belly is an estimate - weigh
    your robot and measure it (balance it on a ruler along x and along z).
  - stability margin 1 cm: the gait shifts the body so that the centre of mass
    stays at least this far inside the support triangle of the standing feet.
  - controller: a Mini Maestro 12 configured for 800-2200 us per channel (the
    factory 992-2000 us would clamp the +-0.34pi range, which needs 820-2180 us).
  - spline_teeth 25 is an assumption: count your servo's spline.
  - masses are estimates (the thesis weighs nothing): trunk 300 g with the
    battery, the electronics and the four hip servos; per leg a coxa of
    28 g and a femur of 26 g (each carrying a ~20 g servo) and an 8 g tibia:
    548 g in all. Weigh your parts; the gait balances the whole robot's
    centre of mass, which the legs move.
  - what the gait may ask: max_accel 300 rad/s2 and max_jerk 20000 rad/s3
    per joint (the servo's stall torque over its rotor inertia allows about
    1500 rad/s2 unloaded: a fifth keeps torque in reserve), the body 1.5 m/s2
    and 30 m/s3 (well inside friction 1, so planted feet do not slide).
    torque 0.304 N m is the data sheet's 3.1 kg cm at 4.8 V, and no plan asks
    a joint for more than 95 % of it (max_load); stiffness and rotor
    inertia are typical of a digital micro servo (used by the physics
    simulator only).
servo:                             # defaults for every joint; a joint may override any of them
  model: Savox SH-0255MG
  center_us: 1500                  # µs at the servo's pulse centre (σ = 0)
  us_per_rad: 636.62               # µs per rad of servo angle
  range: 0.34pi                    # usable travel either side of centre
  travel: 145deg                   # nominal full travel (data sheet): the hard stop
  max_speed: 6.54                  # rad/s
  max_accel: 300                   # rad/s², what the gait may ask of a joint
  max_jerk: 20000                  # rad/s³
  torque: 0.304                    # N·m at stall
  max_load: 0.95                   # share of the stall torque a plan may ask of a joint
  stiffness: 8.0                   # N·m/rad of position error (physics simulator)
  rotor_inertia: 2e-4              # kg·m², motor and gears at the output (physics simulator)
  spline_teeth: 25                 # teeth on the output spline (re-seating steps)
controller:
  type: maestro                    # maestro | ssc32
  baud: 115200
  min_us: 800                      # pulse range the controller is configured for, µs
  max_us: 2200
  channels: 12
body:
  height: 6.0                      # H: ground to the body's lowest point, cm
  com: [0.0, 3.0, -1.5]            # the trunk's centre of mass in the body frame, cm
  mass: 300                        # g: the trunk with what it carries
gait:
  step_height: 2.0                 # h: foot lift during a swing, cm
  r_off: 8.8                       # inner radius of the reach sector, cm
  r_reach: 7.0                     # radial depth of the sector, cm
  phi_op: 90deg                    # angular width of the sector
  stability_margin: 1.0            # CoM and ZMP this far inside the support polygon, cm
  rate_hz: 50.0                    # control ticks per second
  max_body_accel: 150              # cm/s², the body's horizontal acceleration
  max_body_jerk: 3000              # cm/s³
legs:
  RF:
    mount: [5.2462, 1.285, 7.4962] # joint 1 axis at joint 2's height, cm
    d1: 3.22
    d2: 7.5
    d3: 10.7593
    d3x: -0.45
    masses: [28, 26, 8]            # g: coxa, femur, tibia, each with the servo it carries
    joints:                        # 1 hip yaw, 2 hip pitch, 3 knee
      - channel: 0                 # RF.1 hip yaw (coxa)
        offset: 0.25pi             # θ = offset + q
        direction: -1
        assembly_offset: 0.0       # q at the servo's pulse centre
        negative_limit: -0.25pi
        positive_limit: 0.25pi
      - channel: 1                 # RF.2 hip pitch (femur)
        offset: -0.16pi            # θ = offset + q
        direction: -1
        assembly_offset: 0.02      # q at the servo's pulse centre
        positive_limit: 0.34pi+0.02
      - channel: 2                 # RF.3 knee (tibia)
        offset: 0.5pi              # θ = offset + q
        direction: 1
        assembly_offset: -0.1      # q at the servo's pulse centre
        positive_limit: 0.34pi-0.1
  RB:
    mount: [5.2462, 1.285, -7.4962] # joint 1 axis at joint 2's height, cm
    d1: 3.22
    d2: 7.5
    d3: 10.7593
    d3x: 0.45
    masses: [28, 26, 8]            # g: coxa, femur, tibia, each with the servo it carries
    joints:                        # 1 hip yaw, 2 hip pitch, 3 knee
      - channel: 3                 # RB.1 hip yaw (coxa)
        offset: 0.75pi             # θ = offset + q
        direction: -1
        assembly_offset: -0.21     # q at the servo's pulse centre
        negative_limit: -0.25pi
        positive_limit: 0.25pi
      - channel: 4                 # RB.2 hip pitch (femur)
        offset: -0.16pi            # θ = offset + q
        direction: 1
        assembly_offset: 0.1       # q at the servo's pulse centre
        negative_limit: -(0.34pi-0.1)
      - channel: 5                 # RB.3 knee (tibia)
        offset: 0.5pi              # θ = offset + q
        direction: -1
        assembly_offset: 0.005     # q at the servo's pulse centre
        negative_limit: -(0.34pi-0.005)
  LF:
    mount: [-5.2462, 1.285, 7.4962] # joint 1 axis at joint 2's height, cm
    d1: 3.22
    d2: 7.5
    d3: 10.7593
    d3x: 0.45
    masses: [28, 26, 8]            # g: coxa, femur, tibia, each with the servo it carries
    joints:                        # 1 hip yaw, 2 hip pitch, 3 knee
      - channel: 6                 # LF.1 hip yaw (coxa)
        offset: -0.25pi            # θ = offset + q
        direction: -1
        assembly_offset: -0.12     # q at the servo's pulse centre
        negative_limit: -0.25pi
        positive_limit: 0.25pi
      - channel: 7                 # LF.2 hip pitch (femur)
        offset: -0.16pi            # θ = offset + q
        direction: 1
        assembly_offset: 0.02      # q at the servo's pulse centre
        negative_limit: -(0.34pi-0.02)
      - channel: 8                 # LF.3 knee (tibia)
        offset: 0.5pi              # θ = offset + q
        direction: -1
        assembly_offset: 0.05      # q at the servo's pulse centre
        negative_limit: -(0.34pi-0.05)
  LB:
    mount: [-5.2462, 1.285, -7.4962] # joint 1 axis at joint 2's height, cm
    d1: 3.22
    d2: 7.5
    d3: 10.7593
    d3x: -0.45
    masses: [28, 26, 8]            # g: coxa, femur, tibia, each with the servo it carries
    joints:                        # 1 hip yaw, 2 hip pitch, 3 knee
      - channel: 9                 # LB.1 hip yaw (coxa)
        offset: -0.75pi            # θ = offset + q
        direction: -1
        assembly_offset: 0.0       # q at the servo's pulse centre
        negative_limit: -0.25pi
        positive_limit: 0.25pi
      - channel: 10                # LB.2 hip pitch (femur)
        offset: -0.16pi            # θ = offset + q
        direction: -1
        assembly_offset: 0.02      # q at the servo's pulse centre
        positive_limit: 0.34pi+0.02
      - channel: 11                # LB.3 knee (tibia)
        offset: 0.5pi              # θ = offset + q
        direction: 1
        assembly_offset: -0.1      # q at the servo's pulse centre
        positive_limit: 0.34pi-0.2
history: []                        # what recording changed: when, what, old, new
