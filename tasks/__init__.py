"""The bundled task files (shipped as kdh_kb.tasks; see kdh_kb/resources.py)."""
