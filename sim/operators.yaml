# Simulated operator profiles (times in seconds, speeds in m/s). Each timing is drawn from a
# normal distribution {mean, sd}, clipped at 10 % of the mean, from the episode's seeded RNG.
# Values are chosen from plain human-motion figures (hand reach ~0.5-1 m/s, choice reaction
# ~0.5-1 s, walking ~1 m/s), not fitted to any result.
profiles:
  default:
    reaction_time: {mean: 0.8, sd: 0.2}    # seeing the robot take a block -> signalling "wrong"
    patience: {mean: 2.0, sd: 0.5}         # robot idle this long -> the operator asks explicitly
    hover_time: {mean: 0.8, sd: 0.2}       # hand held over a signal block
    grip_time: {mean: 0.4, sd: 0.1}        # taking or letting go of a block
    hand_speed: 0.8
    walk_speed: 0.9
    walk_probability: 0.15                 # after each placed stripe, walk to the other side
    clearance: 0.45                        # waits until the tool is this far from a handover table
  hasty:
    reaction_time: {mean: 0.5, sd: 0.1}
    patience: {mean: 1.0, sd: 0.3}
    hover_time: {mean: 0.5, sd: 0.1}
    grip_time: {mean: 0.3, sd: 0.05}
    hand_speed: 1.1
    walk_speed: 1.2
    walk_probability: 0.3
    clearance: 0.35
  careful:
    reaction_time: {mean: 1.2, sd: 0.3}
    patience: {mean: 3.5, sd: 1.0}
    hover_time: {mean: 1.2, sd: 0.3}
    grip_time: {mean: 0.6, sd: 0.15}
    hand_speed: 0.5
    walk_speed: 0.7
    walk_probability: 0.05
    clearance: 0.55                        # the arm at home is 0.59 m from the left handover table
  human:                                   # the default operator's timings, with human-like reaches
    reaction_time: {mean: 0.8, sd: 0.2}
    patience: {mean: 2.0, sd: 0.5}
    hover_time: {mean: 0.8, sd: 0.2}
    grip_time: {mean: 0.4, sd: 0.1}
    hand_speed: 0.8                        # mean speed; minimum-jerk reaches peak at 1.875x
    walk_speed: 0.9
    walk_probability: 0.15
    clearance: 0.45
    reach_curvature: 0.07                  # sideways bow: sd 7 % of the reach's length (reaches are near straight, slightly curved: Morasso 1981)
    reach_variability: 0.2                 # duration: sd 20 % (log-normal)
  starts_flags:                            # picks up the flag's first block itself (thesis: rules + MediaPipe)
    reaction_time: {mean: 0.8, sd: 0.2}
    patience: {mean: 2.0, sd: 0.5}
    hover_time: {mean: 0.8, sd: 0.2}
    grip_time: {mean: 0.4, sd: 0.1}
    hand_speed: 0.8
    walk_speed: 0.9
    walk_probability: 0.15
    clearance: 0.45
    pick_first_probability: 1.0
  erratic:                                 # hovers at random moments, repeats, changes its mind
    reaction_time: {mean: 0.8, sd: 0.2}
    patience: {mean: 2.0, sd: 0.5}
    hover_time: {mean: 0.6, sd: 0.2}
    grip_time: {mean: 0.4, sd: 0.1}
    hand_speed: 0.8
    walk_speed: 0.9
    walk_probability: 0.15
    clearance: 0.45
    random_hover_rate: 0.08                # per second
    change_mind_probability: 0.5
  intruder:                                # reaches into the arm's path during fetches
    reaction_time: {mean: 0.8, sd: 0.2}
    patience: {mean: 2.0, sd: 0.5}
    hover_time: {mean: 0.8, sd: 0.2}
    grip_time: {mean: 0.4, sd: 0.1}
    hand_speed: 0.8
    walk_speed: 0.9
    walk_probability: 0.15
    clearance: 0.45
    intrude_probability: 1.0               # every fetch, when the tool comes within 1.1 m of the hand
