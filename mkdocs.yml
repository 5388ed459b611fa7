# The documentation site: `pip install -e '.[docs]'`, then `mkdocs serve` (live preview) or
# `mkdocs build --strict` (what CI runs: a warning, such as a broken link or a page left out of the nav, fails).
site_name: ood-bench
site_description: >-
  How well do robot foundation policies generalise visually out of domain? SIMPLER's Google-robot
  pick-coke-can visual-matching scene on ManiSkill3, with ReVLA's YCB targets.
site_dir: build/site            # under build/, which git ignores
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - navigation.indexes
    - toc.follow
    - search.suggest
    - search.highlight
    - content.code.copy
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      toggle: {icon: material/weather-night, name: Dark mode}
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      toggle: {icon: material/weather-sunny, name: Light mode}

# Every link, anchor and page is checked; with strict: true each finding fails the build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.tabbed:
      alternate_style: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]            # read the package from the checkout (static analysis: nothing is imported)
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_object_full_path: false
            show_signature_annotations: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Commands: commands.md
      - Suites and episodes: suites.md
      - The environment: environment.md
      - Policies and serving: policies.md
      - Bring your own policy: byo-policy.md
      - Records and tables: records.md
      - The report: report.md
      - Performance and scaling out: performance.md
  - The benchmark:
      - Protocol and the paper's numbers: protocol.md
      - Fidelity to SIMPLER: fidelity.md
      - The scripted oracle's results: results.md
      - "ReVLA: reversal and the depth probe": revla.md
  - Development:
      - Contributing: contributing.md
      - Repository layout: layout.md
  # Generated from the docstrings of the layered package (ood_bench/benchmark, sim, run, policies, results,
  # report, revla, cli). These pages name the modules; a module that does not exist fails the strict build.
  - API reference:
      - reference/index.md
      - ood_bench.benchmark: reference/benchmark.md
      - ood_bench.sim: reference/sim.md
      - ood_bench.run: reference/run.md
      - ood_bench.policies: reference/policies.md
      - ood_bench.simpler: reference/simpler.md
      - ood_bench.results: reference/results.md
      - ood_bench.report: reference/report.md
      - ood_bench.revla: reference/revla.md
      - ood_bench.cli: reference/cli.md
