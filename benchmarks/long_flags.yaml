# Longer flags (4 and 5 stripes) from the default inventory, for benchmarks/anticipation.py.
inventory: {red: 2, dark_blue: 2, light_blue: 2, white: 1, yellow: 1, green: 1, orange: 1}
flags:
  Harbour: [dark_blue, white, dark_blue, red]
  Meadow: [green, yellow, light_blue, red]
  Dusk: [orange, red, dark_blue, light_blue]
  Tide: [light_blue, dark_blue, light_blue, white, dark_blue]
  Ember: [red, orange, yellow, red]
  Orchard: [green, red, yellow, orange, white]
  Glacier: [white, light_blue, dark_blue, light_blue]
  Market: [yellow, green, red, dark_blue, orange]
