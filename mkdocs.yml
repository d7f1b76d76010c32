# The documentation site: `mkdocs build --strict` (the `docs` extra; tests/test_docs.py runs it).
site_name: kinexplore
site_description: >-
  A Gymnasium benchmark for exploring unknown planar linkages with two robot arms
  (Kumar, Yun, Bajcsy 1989)
docs_dir: docs
# the hooks (the package's search path for the API pages, each environment's registration, the
# tested versions, the leaderboard from the committed submissions) are build code, not pages
exclude_docs: |
  _hooks/
hooks:
  - docs/_hooks/package_path.py
  - docs/_hooks/registration.py
  - docs/_hooks/tested_versions.py
  - docs/_hooks/leaderboard.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            # the project's own docstring habits, read as written (see the file)
            extensions:
              - docs/_hooks/docstrings.py:ProjectDocstrings
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - Overview: environments/index.md
      - Scissors-v0: environments/scissors.md
      - Glasses-v0: environments/glasses.md
      - Linkage-v0: environments/linkage.md
      - LinkageFriction-v1: environments/friction.md
      - LinkageFragile-v0: environments/fragile.md
      - LinkageHard-v1: environments/hard.md
      - LinkageOOD-v0: environments/ood.md
  - Identification: identification.md
  - Agents: agents.md
  - Training: training.md
  - Benchmarks and findings: benchmarks.md
  - Leaderboard: leaderboard.md
  - Reproducing the paper: reproducing.md
  - API reference:
      - kinexplore.identification: api/identification.md
      - kinexplore.envs: api/envs.md
      - kinexplore.baselines: api/baselines.md
      - kinexplore.agents: api/agents.md
      - kinexplore.cli: api/cli.md
