# The documentation site: .venv/bin/mkdocs serve (or build; .ci/run builds it with --strict).
site_name: handdesign
site_description: Automated design of special-purpose robot hands for in-hand manipulation tasks
docs_dir: docs
site_dir: site
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Quick start: quickstart.md
  - The pipeline:
      - Contacts and the floating plan: contacts.md
      - The hand: hand.md
      - Simulation: simulation.md
      - Fabrication: fabrication.md
      - Grasps of the human hand: grasps.md
  - Using it:
      - Configuration: configuration.md
      - Several tasks, several hands: several.md
      - Sweeps on Dask: sweeps.md
      - Cache, artifacts and reports: engine.md
      - Regression and reproducibility: regression.md
  - Reference:
      - Configuration reference: reference/config.md
      - API: reference/api.md
      - Layout: layout.md
      - References: references.md
# the hook writes the configuration reference from the schemas (not a page of the site)
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/config_reference.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
markdown_extensions:
  # the references are the README's own list, included from it
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - tables
  - admonition
  - toc:
      permalink: true
validation:
  links:
    anchors: warn
