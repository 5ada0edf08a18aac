# Documentation site of ffsm (issue #23): `make docs` builds it with warnings as errors
# (test/test_docs.py does the same in `make test`); `.venv/bin/mkdocs serve` serves it.
site_name: ffsm — load-carrying capacity of free-floating space manipulators
docs_dir: docs
site_dir: ffsm_ws/build/site
strict: true
theme:
  name: mkdocs
  navigation_depth: 3
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [ffsm_ws/src/ffsm_analysis]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Use:
      - Use over ROS 2: ros.md
      - Interface reference: interfaces.md
      - Trust model and request bounds: trust.md
      - Configuration: configuration.md
      - Analyze your own robot: robots.md
      - Tasks, constraints and redundancy: tasks.md
      - Geometry and collisions: geometry.md
  - Results:
      - Results versus the paper: results.md
      - What the analysis shows: analysis.md
      - Planning the motion: planning.md
      - Attitude control by wheels: wheels.md
      - Capacity atlas: atlas.md
  - Engineering:
      - Architecture: architecture.md
      - Python API: api.md
      - Testing: testing.md
      - Benchmarks: benchmarks.md
      - Limitations and open points: limitations.md
