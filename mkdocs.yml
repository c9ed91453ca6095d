site_name: airsar-marl
site_description: Human-robot search and rescue under uncertainty, with a PettingZoo environment, pluggable responder models and POMCP with active intention recognition.
repo_name: airsar-marl
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - mkdocs-click
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The world: concepts/world.md
      - The drone's sensor: concepts/sensing.md
      - Responders: concepts/responders.md
      - Beliefs: concepts/beliefs.md
      - Planners: concepts/planners.md
      - Safety: concepts/safety.md
      - Fleets: concepts/fleets.md
      - Evaluation: concepts/evaluation.md
      - Architecture: concepts/architecture.md
  - How-tos:
      - Your own responder model: how-to/own-responder.md
      - Your own drone: how-to/own-drone.md
      - A sweep on Ray: how-to/ray-sweep.md
      - A user study with airsar play: how-to/user-study.md
      - Fitting people: how-to/fitting-people.md
      - A learned drone: how-to/learned-drone.md
  - Benchmarks: benchmarks.md
  - Command line: cli.md
  - API reference:
      - airsar_marl: reference/airsar_marl.md
      - responders: reference/responders.md
      - planners: reference/planners.md
      - evaluation: reference/evaluation.md
