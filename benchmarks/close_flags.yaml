# Flags with close colours (gold/yellow/orange/red, black/blue) for benchmarks/perception.py.
inventory: {black: 1, red: 2, gold: 1, yellow: 1, blue: 1, green: 1, orange: 1, white: 1}
flags:
  Germany: [black, red, gold]
  Belgium: [black, gold, red]
  Lithuania: [gold, green, red]
  Mauritius: [red, blue, yellow, green]
  Armenia: [red, blue, orange]
  Colombia: [yellow, blue, red]
  Austria: [red, white, red]
