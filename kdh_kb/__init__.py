"""kdh_kb: knowledge-based grasp planning and grasp force computation for dextrous multi-finger hands.

Layers (each imports only from the ones above it):
math -> models -> methods -> knowledge -> faces.
"""
__version__ = "0.1.0"
