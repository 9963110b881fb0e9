site_name: bvlos
site_description: Plan BVLoS drone flights of maximum dependability from real maps
docs_dir: docs
strict: true
# links and anchors that do not resolve fail the strict build
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
repo_name: bvlos

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

nav:
  - Home: index.md
  - User guide:
      - Command line: cli.md
      - Area file: area-file.md
      - Outputs: outputs.md
      - Errors and bad input: errors.md
      - Performance and batch runs: performance.md
      - Region scale: region.md
  - Model:
      - Model specification: model.md
      - Link models: link-models.md
      - Ground risk: ground-risk.md
      - Terrain: terrain.md
      - Time: time.md
      - Operational volumes: utm.md
  - Internals:
      - Architecture: architecture.md
      - API reference: reference/api.md
      - Modules:
          - Base modules: reference/internals/base.md
          - config: reference/internals/config.md
          - io: reference/internals/io.md
          - model: reference/internals/model.md
          - ingest: reference/internals/ingest.md
          - plan: reference/internals/plan.md
          - workflow: reference/internals/workflow.md
          - export: reference/internals/export.md

plugins:
  - search
  # links to any heading by its id ([model §3][model-link]) from the docstrings too
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_root_toc_entry: true
            show_if_no_docstring: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            members_order: source
            heading_level: 3
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
