# The documentation site: `mkdocs build --strict` (CI runs it; a broken link, anchor or API
# reference fails). Pages are Markdown in docs/; the API reference comes from the numpydoc
# docstrings through mkdocstrings. Dependencies: the `docs` extra of pyproject.toml.
site_name: auvsim
site_description: MuJoCo testbed for the INFANTE AUV with nonlinear H-infinity steering control
docs_dir: docs
# docs/griffe_sphinx_roles.py renders the docstrings' Sphinx roles; it is code, not a page.
exclude_docs: |
  *.py
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - search.highlight
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            members_order: source
nav:
  - Home: index.md
  - Start:
      - Installing: install.md
      - Commands: commands.md
      - Scenarios: scenarios.md
  - Physics and control:
      - The ocean: ocean.md
      - Controllers: controllers.md
      - The paper's experiments: reproduce.md
      - Campaigns: campaigns.md
      - Learning controllers: learning.md
  - MAVLink and autopilots:
      - Ground stations: ground-stations.md
      - Autopilots in the loop: autopilots.md
      - PX4: px4.md
      - ArduSub: ardusub.md
  - Code:
      - Python API: python-api.md
      - API reference:
          - reference/index.md
          - controllers.nhsf: reference/nhsf.md
          - controllers.hinf_synthesis: reference/hinf_synthesis.md
          - controllers.base: reference/base.md
          - auvsim.runs.core: reference/core.md
          - auvsim.physics.simulator: reference/simulator.md
          - telemetry.record: reference/record.md
  - Evidence:
      - How results are checked: checks.md
      - Performance: performance.md
  - How it is built:
      - Design: design.md
      - The model: model.md
