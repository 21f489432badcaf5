site_name: causalnav
site_description: Causal navigation by continuous-time neural networks, reproduced on an embedded MuJoCo simulator.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    primary: red
    accent: red
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            show_root_heading: true
            show_source: false
            members_order: source
            docstring_style: google
            show_if_no_docstring: false
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Worlds: guide/worlds.md
      - The simulator and the env: guide/sim.md
      - Tasks, pilots and the flight loop: guide/tasks.md
      - The expert and its data: guide/expert-data.md
      - Models: guide/models.md
      - Training: guide/training.md
      - Closed loop: guide/closed-loop.md
      - Learning to recover: guide/recover.md
      - Analysis: guide/analysis.md
      - Reproduce: guide/reproduce.md
      - Cosys-AirSim: guide/airsim.md
      - Scale out: guide/scale-out.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Where the time goes: profile.md
  - Results:
      - results/index.md
      - Smoke preset: results/smoke.md
      - Table 4 by sight: results/table4.md
      - Table 4, static half: results/table4-static.md
      - Results history: history.md
      - Ablation history: ablation.md
  - API reference:
      - api/index.md
      - Env contract: api/sim.md
      - Tasks: api/tasks.md
      - Models: api/models.md
      - Training: api/training.md
      - Evaluation: api/evaluation.md
      - Report: api/report.md
