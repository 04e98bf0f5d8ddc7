site_name: pavedem
site_description: Aggregate images -> shape indices -> DEM clump templates -> aggregate database -> ACWGAN-gp expansion -> 2D DEM
docs_dir: docs
site_dir: target/site   # under target/, which git ignores
strict: true
exclude_docs: |
  _hooks/
  *.py
hooks:
  - docs/_hooks/source_links.py

theme:
  name: material
  font: false          # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Stages:
      - Imaging and shape indices: imaging.md
      - Templates and database: database.md
      - The GAN: gan.md
      - The DEM engine: engine.md
      - Scenarios: scenarios.md
      - Gradations: gradations.md
      - Sweeps: sweeps.md
      - The repose-angle test: repose.md
      - The paving model: paving.md
      - The report: report.md
  - Validation: validation.md
  - Reliability: reliability.md
  - Performance: performance.md

validation:
  links:
    anchors: warn
