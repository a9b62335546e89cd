# The flag cell (metres, robot base frame; z = 0 is the table top). See cellbrain.sim.layout.
table: {center: [0.35, 0.25], size: [2.4, 2.6], thickness: 0.05}
robot: {home: [0.05, 0.35, 0.45]}
block: {size: 0.05, mass: 0.1}
approach: 0.15                    # approach/retreat height above grasp and put-down poses (clears the stock)
stock:                            # the thesis's grid behind the robot, filled column by column
  origin: [-0.36, 0.543]
  rows: 2
  row_step: -0.13                 # x step between rows
  column_step: 0.14               # y step between columns
signal_blocks: {origin: [0.88, -0.30], step: 0.085, size: 0.03}   # one per colour, then violet
handover: {left: [0.62, 0.52], right: [0.62, -0.52]}
flag_area: [1.02, 0.0]
operator:
  left: [1.35, 0.30]
  right: [1.35, -0.30]
  hand_rest: [0.16, 0.0, 0.20]    # hand offset from the body when idle
palette:                          # RGB 0..1; a colour must be here or a named colour (cellbrain.vision.palette)
  red: [0.80, 0.08, 0.08]
  orange: [0.95, 0.45, 0.05]
  yellow: [0.95, 0.85, 0.10]
  green: [0.15, 0.62, 0.20]
  light_blue: [0.45, 0.75, 0.95]
  dark_blue: [0.05, 0.15, 0.55]
  white: [0.95, 0.95, 0.95]
  violet: [0.55, 0.20, 0.75]
safety:
  reaction_time: 0.1              # T_r, s
  stopping_time: 0.3              # T_s, s
  intrusion: 0.10                 # C, m (hand reach)
  uncertainty: 0.05               # Z_d + Z_r, m
cameras:                          # rendered headless with pybullet's TinyRenderer
  top: {eye: [0.45, 0.22, 4.0], target: [0.45, 0.22, 0.0], up: [-1, 0, 0], fov: 38, size: [640, 480], near: 2.5, far: 4.5}
  front: {eye: [0.80, 0.0, 0.45], target: [1.35, 0.0, 0.25], up: [0, 0, 1], fov: 62, size: [240, 180], near: 0.1, far: 3.0}
perception:                       # written by `cellbrain perception calibrate`
  table: [131.0, 100.0, 71.0]            # the table's RGB at calibration (white balance)
  hsv:
    red: [[173, 186, 121], [7, 255, 255]]
    dark_blue: [[107, 189, 61], [121, 255, 201]]
    light_blue: [[95, 90, 157], [109, 180, 255]]
    white: [[0, 0, 157], [180, 45, 255]]
    yellow: [[19, 184, 157], [33, 255, 255]]
    green: [[56, 150, 78], [70, 240, 218]]
    orange: [[6, 198, 157], [20, 255, 255]]
    violet: [[132, 143, 109], [146, 233, 249]]
    skin: [[5, 40, 114], [21, 131, 255]]
