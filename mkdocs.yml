site_name: cellbrain
site_description: Run a human-robot collaborative cell from a rule engine
repo_url: https://example.invalid/cellbrain
docs_dir: docs
strict: true
theme:
  name: material
  features: [content.code.copy, navigation.sections]
nav:
  - Home: index.md
  - Tutorials:
      - Flag and rule files: tutorials/files.md
      - Your own cell as a plugin: tutorials/plugin.md
      - Embedding cellbrain: tutorials/embedding.md
      - Comparing policies at scale: tutorials/sweeps.md
  - Safety and the decision loop: loop.md
  - 'Anticipation: bounds, intent, pre-positioning': anticipation.md
  - Camera perception on any camera: perception.md
  - Grasp recognition for new operators: grasp.md
  - Fault injection: faults.md
  - From simulation to your robot: real_cell.md
  - Speed and learning: speed_and_learning.md
  - How the package is layered: layers.md
  - API reference: reference.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx
markdown_extensions:
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences
