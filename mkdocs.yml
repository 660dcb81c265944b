site_name: powervalve
site_description: Trajectory filtering and move planning for underactuated mechanisms under a limit on their unactuated energy
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - Design: design.md
  - The valve: valve.md
  - The planner: planner.md
  - API reference:
      - powervalve: api/powervalve.md
      - System: api/system.md
      - Valve: api/valve.md
      - Planner: api/plan.md
      - References and simulation: api/simulation.md
      - Scenarios and results: api/io.md
      - Uncertainty, plants, Monte Carlo: api/uncertainty.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: false
