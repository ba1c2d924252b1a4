# The docs site over docs/ (pip install -e ".[docs]"; mkdocs serve, or mkdocs build --strict: tests/test_site.py).
# The pages are plain Markdown that read the same on GitHub; the API reference (docs/api.md) is built from the
# docstrings by mkdocstrings.
site_name: gc-env
site_description: White and Xu's active Z gravity compensation system as Gymnasium environments, its controllers and residual RL agents
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false  # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Environment: environment.md
  - Controllers: controllers.md
  - Agents: agents.md
  - Training: training.md
  - Studies: studies.md
  - Analysis: analysis.md
  - Results: results.md
  - Robustness: robustness.md
  - Your own rig: identification.md
  - Safety: safety.md
  - Commands: commands.md
  - API reference: api.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
not_in_nav: |
  /studies/**
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            # the docstrings list grouped arguments ("a, b: ...") the Google style does not name one by one
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
