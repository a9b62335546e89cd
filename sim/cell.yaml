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
  method: lab
  lab:                            # centre [L, a, b] and covariance (ΔE²)
    red: {centre: [40.16, 61.61, 47.48], covariance: [[7.431, 3.478, 4.068], [3.478, 13.243, 5.662], [4.068, 5.662, 23.132]]}
    dark_blue: {centre: [19.4, 31.91, -55.37], covariance: [[8.501, -6.928, 3.261], [-6.928, 42.196, -29.206], [3.261, -29.206, 28.832]]}
    light_blue: {centre: [69.38, -10.19, -29.36], covariance: [[9.043, -5.853, 4.904], [-5.853, 32.54, -27.272], [4.904, -27.272, 37.487]]}
    white: {centre: [87.9, 0.69, -0.89], covariance: [[13.382, -5.526, 5.763], [-5.526, 33.567, -17.977], [5.763, -17.977, 31.241]]}
    yellow: {centre: [80.28, -8.49, 78.66], covariance: [[7.584, -3.677, 3.015], [-3.677, 40.227, -0.372], [3.015, -0.372, 7.989]]}
    green: {centre: [52.72, -50.35, 41.76], covariance: [[10.139, -4.598, 4.521], [-4.598, 10.403, -7.2], [4.521, -7.2, 20.884]]}
    orange: {centre: [58.02, 40.28, 63.98], covariance: [[9.566, -0.888, 5.178], [-0.888, 37.316, 3.669], [5.178, 3.669, 11.757]]}
    violet: {centre: [38.55, 56.91, -52.95], covariance: [[7.071, -2.722, 2.26], [-2.722, 21.284, -12.001], [2.26, -12.001, 36.746]]}
    skin: {centre: [74.22, 9.37, 20.3], covariance: [[37.516, -0.247, 5.959], [-0.247, 50.068, -20.525], [5.959, -20.525, 33.807]]}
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
