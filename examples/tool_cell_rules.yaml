# The grasped tool decides the part (examples/tool_handover.py).
rules:
  - name: screwdriver-needs-screws
    when: {delivered: [], grasped: screwdriver, min_confidence: 0.8}
    then: {fetch: screws}
  - name: bottle-needs-funnel
    when: {delivered: [], grasped: bottle, min_confidence: 0.8}
    then: {fetch: funnel}
  - name: phone-needs-charger
    when: {delivered: [], grasped: phone, min_confidence: 0.8}
    then: {fetch: charger}
  - name: cube-needs-lid
    when: {delivered: [], grasped: cube, min_confidence: 0.8}
    then: {fetch: lid}
