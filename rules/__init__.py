"""The bundled CLIPS knowledge base (shipped as kdh_kb.rules; see kdh_kb/resources.py)."""
