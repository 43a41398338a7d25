# The docs site: `make docs` builds it into site/ (mkdocs build --strict).
site_name: hmpc
site_description: Hierarchical model predictive control of UAV teams with passive ES sensors
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
  navigation_depth: 3
  # Code is highlighted by Pygments at build time (CSS from docs_hooks.py): no CDN script.
  highlightjs: false
extra_css:
  - assets/pygments.css
# The examples/ gallery is generated at build time from examples/*.py (never stale).
hooks:
  - docs_hooks.py
exclude_docs: |
  *.parquet
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            show_if_no_docstring: false
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Topics:
      - Architecture: architecture.md
      - "Outputs: names and units": outputs.md
      - Performance: performance.md
      - Safety: safety.md
      - Tracking: tracking.md
      - "Sensors: comms emitters": sensors-comms-emitters.md
      - "Sensors: received power": sensors-received-power.md
      - "Sensors: clutter and association": sensors-clutter.md
      - "Sensors: scan-based": sensors-scan-based.md
      - "Sensors: TDOA": sensors-tdoa.md
      - Sweeps: sweeps.md
      - Stability: stability.md
      - "Mixed platforms": mixed-platforms.md
      - Delays: delays.md
      - Campaigns:
          - campaigns/README.md
          - thesis-4.6.1: campaigns/thesis-4.6.1/report.md
          - thesis-4.6.2: campaigns/thesis-4.6.2/report.md
          - thesis-5.5: campaigns/thesis-5.5/report.md
          - trackers: campaigns/trackers/report.md
          - trackers-5.5: campaigns/trackers-5.5/report.md
          - delays: campaigns/delays/report.md
          - manoeuvring: campaigns/manoeuvring/report.md
  - API reference:
      - hmpc: api/hmpc.md
      - hmpc.config: api/scenario.md
      - hmpc.core.components: api/components.md
      - hmpc.plots.run: api/plots.md
      - hmpc.core.geometry: api/geometry.md
      - hmpc.tracking.kalman: api/tracking.md
      - hmpc.tracking.imm: api/imm.md
      - hmpc.sensors.bearing.filter: api/bearing_ekf.md
      - hmpc.bounds.pcrlb: api/bound.md
      - hmpc.planning: api/planning.md
      - hmpc.control: api/control.md
      - hmpc.analysis: api/analysis.md
      - Geodesy, export, replay: api/ecosystem.md
      - More modules: api/more.md
  # docs_hooks.py fills this section with one page per examples/*.py.
  - Gallery: gallery/index.md
