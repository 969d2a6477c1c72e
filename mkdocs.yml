# The documentation site: `mkdocs serve` to browse, `mkdocs build --strict`
# to check (the test suite runs it when mkdocs is installed: pip install -e '.[dev]').
site_name: proto-ref
site_description: Reference semantics, compiler, VM and approximation-error analyser for Proto on robot swarms
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Guide: guide.md
  - Language:
      - Special forms: forms.md
      - Primitives: language.md
  - Semantics: semantics.md
  - MIT Proto comparison: mit-proto-comparison.md
  - Report schema: report-schema.md
  - Performance: performance.md
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
