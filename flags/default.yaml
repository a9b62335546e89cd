# The thesis's flag set: 14 three-stripe flags built from 10 big blocks.
# Nigeria (green, white, green) is left out: the inventory has one green block.
inventory:
  red: 2
  dark_blue: 2
  light_blue: 2
  white: 1
  yellow: 1
  green: 1
  orange: 1
flags:
  Barbados: [dark_blue, orange, dark_blue]
  Cameroon: [green, red, yellow]
  France: [dark_blue, white, red]
  Guatemala: [light_blue, white, light_blue]
  Guinea: [red, yellow, green]
  Ireland: [green, white, orange]
  Italy: [green, white, red]
  Ivory Coast: [orange, white, green]
  Mali: [green, yellow, red]
  Mongolia: [red, dark_blue, red]
  Peru: [red, white, red]
  Portugal: [green, red, red]
  Romania: [dark_blue, yellow, red]
  St. Vincent Grenadines: [dark_blue, yellow, green]
