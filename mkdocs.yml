# The documentation site: `mkdocs serve` to browse it, `mkdocs build --strict` to check it
# (tests/docs/test_site.py runs the strict build in the suite). The pages are docs/*.md; the
# API reference is generated from the docstrings under src/ by mkdocstrings.
site_name: continual_slam
site_description: An open PyTorch Lightning framework for continual SLAM
docs_dir: docs
site_dir: site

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
  - attr_list
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            # The docstrings are prose (with some Args: / Returns: blocks); rendered as Markdown.
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2

# docs/results/ holds the committed result files (json, txt, png) that `cslam results render`
# makes the tables and figures from; they are copied as static files (the pages show the
# figures) and are not pages of the navigation.
not_in_nav: |
  /results/**

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Glossary: glossary.md
  - Datasets: datasets.md
  - Live use: live.md
  - The viewer: viewer.md
  - Strategies and buffers: strategies-and-buffers.md
  - Extending:
      - extending/index.md
      - A strategy: extending/strategy.md
      - An add-on: extending/addon.md
      - A replay buffer: extending/buffer.md
      - A dataset: extending/dataset.md
      - A SLAM backend: extending/slam_backend.md
  - Evaluation and the protocol:
      - The protocol: protocol.md
      - Loop closure: loop_closure.md
      - Depth and map quality: depth_and_maps.md
      - Fidelity to the paper: fidelity.md
  - Performance: performance.md
  - Scaling out: scaling.md
  - Faults and resuming: faults.md
  - Architecture: architecture.md
  - API reference:
      - api/index.md
      - Deployment: api/deploy.md
      - Online adaptation: api/options.md
      - Strategies: api/strategies.md
      - Replay buffers: api/buffers.md
      - SLAM backends: api/slam.md
      - Datasets: api/data.md
      - Losses: api/losses.md
      - Evaluation: api/evaluation.md
      - Registries: api/registry.md
