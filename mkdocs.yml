site_name: ocp_hand
site_description: Key frames of a human grasp to smooth, valid, animation-rate hand trajectories
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - The command line: cli.md
  - Problem files and the model: problems.md
  - Methods: methods.md
  - The trajectory optimisation: optimisation.md
  - The data glove: glove.md
  - Live loop and rigs: live.md
  - A finger the glove loses: synergies.md
  - Batch: batch.md
  - Development: development.md
  - API reference: api.md
