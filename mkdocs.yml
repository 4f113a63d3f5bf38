site_name: kdh_kb
site_description: Knowledge-based grasp planning and grasp force computation for the Karlsruhe Dextrous Hand
docs_dir: docs
site_dir: out/site
nav:
  - Tutorial: tutorial.md
  - API reference: reference.md
  - Task files: task-files.md
  - Rule-based planner: planner.md
  - Optimisation: optimisation.md
  - Motion: motion.md
  - Force simulator: force-simulator.md
  - Pictures: pictures.md
  - Batch: batch.md
  - Layout: layout.md
  - Start-up and threads: startup.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            members_order: source
            show_root_heading: true
