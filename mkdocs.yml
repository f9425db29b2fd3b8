# The documentation site: the guides in docs/ and an API reference generated from the
# docstrings (tools/mkdocs_reference.py). Build: pip install ".[docs]" && mkdocs build
site_name: navkit
site_description: Local planners of a mobile robot in pedestrian crowds, compared
docs_dir: docs
site_dir: build/docs/site
strict: true
theme:
  name: readthedocs
  navigation_depth: 3
# every page of docs/ (tests/test_docs_site.py checks that none is missing); the hook
# appends the API reference
nav:
  - Home: index.md
  - Simulation: simulation.md
  - Worlds and scenario files: worlds.md
  - Perception: tracking.md
  - Planners: planners.md
  - Evaluation: evaluation.md
  - Learned policies: learning.md
  - Architecture: architecture.md
  - BARN: barn.md
  - Command line: cli.md
hooks:
  - tools/mkdocs_reference.py
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [build/docs/api-src]
          options:
            extensions: [tools/griffe_docstrings.py:DocstringMarkup]
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 1
            members_order: source
            show_submodules: false
            show_signature_annotations: true
            separate_signature: true
            line_length: 88
            show_if_no_docstring: true
            filters: ["!^_[^_]"]
