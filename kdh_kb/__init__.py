"""kdh_kb: knowledge-based grasp planning and grasp force computation for dextrous multi-finger hands.

Layers, lowest first; each imports only from the layers before it in this list:
math -> models -> methods -> knowledge -> faces.
"""
__version__ = "0.1.0"
