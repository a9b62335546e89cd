# A 4-5-stripe flag set written for one held-out measurement of the anticipation policies
# (run once, seeds from 4242: `cellbrain simulate --flags benchmarks/fresh_long_flags.yaml
# --policy P --physics kinematic --episodes 20 --seed 4242 --json`); not used for any choice.
inventory: {red: 2, dark_blue: 2, light_blue: 2, white: 1, yellow: 1, green: 1, orange: 1}
flags:
  Aurora: [green, light_blue, dark_blue, white]
  Coral: [orange, red, white, red]
  Lagoon: [light_blue, green, light_blue, dark_blue]
  Sunset: [yellow, orange, red, dark_blue, red]
  Forest: [green, yellow, dark_blue, white]
  Canyon: [red, orange, yellow, light_blue]
  Storm: [dark_blue, light_blue, white, dark_blue, red]
  Prairie: [yellow, green, orange, light_blue, red]
