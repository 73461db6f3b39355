site_name: clearance
site_description: Bayesian deployment approval of learned controllers from finite validation rollouts
docs_dir: docs
strict: true
theme:
  name: material
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            docstring_style: google
nav:
  - Home: index.md
  - Guides:
      - Commands and exit codes: guides/commands.md
      - Validating a controller: guides/validating.md
      - Any Gymnasium environment: guides/gym.md
      - Which checkpoint to deploy: guides/select.md
      - Where and how often it fails: guides/search.md
      - The zoo, the study and the report: guides/study.md
      - Every regime, and what a wrong answer costs: guides/regimes-and-costs.md
      - After approval: guides/after-approval.md
      - What the gate guarantees: guides/threat-model.md
      - The Python API: guides/python-api.md
  - API reference: reference/api.md
  - Benchmarks: benchmarks.md
  - Layout: layout.md
