site_name: pdfrac_jax
site_description: A differentiable JAX solver for dynamic brittle fracture with the nonlocal model of Lipton & Bhattacharya
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, navigation.top, content.code.copy, search.highlight]
  palette: {scheme: default, primary: blue grey}
hooks: [docs/hooks.py]
markdown_extensions:
  - tables
  - admonition
  - toc: {permalink: true}
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options: {warn_unknown_params: false, warn_missing_types: false}
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_submodules: false
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model and its conventions: model.md
  - Scenes:
      - Writing a scene: scenes.md
      - Every scene key: scene-keys.md
      - Held, pushed and struck: conditions.md
      - Contact and impactors: contact.md
      - Equilibrium, quasi-static loading: quasi-static.md
      - Three dimensions: three-d.md
  - Running:
      - Command line: cli.md
      - Python: python.md
      - Run files: run-files.md
      - Figures and crack read-outs: figures.md
      - What a bad input gets: bad-inputs.md
  - Calibration: calibration.md
  - Differentiating a run, inverse jobs: differentiating.md
  - Sweeps: sweeps.md
  - Several devices: devices.md
  - What accuracy costs: accuracy.md
  - Performance: performance.md
  - Gallery: gallery.md
  - Tests and layout: testing.md
  - API reference:
      - Tiers: api/index.md
      - pdfrac_jax: api/pdfrac_jax.md
      - pdfrac_jax.scene: api/scene.md
      - pdfrac_jax.physics: api/physics.md
      - pdfrac_jax.calibrate: api/calibrate.md
      - pdfrac_jax.analysis: api/analysis.md
      - pdfrac_jax.nondim: api/nondim.md
      - pdfrac_jax.study: api/study.md
      - pdfrac_jax.bench: api/bench.md
extra_css: [stylesheets/extra.css]
