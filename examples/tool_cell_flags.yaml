# The tool cell of examples/tool_handover.py: one part per "flag".
inventory: {screws: 2, funnel: 1, charger: 1, lid: 1}
flags:
  screws: [screws]
  funnel: [funnel]
  charger: [charger]
  lid: [lid]
