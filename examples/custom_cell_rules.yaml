# Rules for examples/custom_cell.py: they use the plugin's `reach` condition (a float).
rules:
  - name: leaning-in-after-green-gets-white
    when: {delivered: [green], reach: {max: 1.2}}
    then: {fetch: white}
  - name: after-green-red
    when: {delivered: [green]}
    then: {fetch: red}
    salience: -1
  - name: after-red-white
    when: {delivered: [red]}
    then: {fetch: white}
  - name: after-dark-blue-yellow
    when: {delivered: [dark_blue]}
    then: {fetch: yellow}
