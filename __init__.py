"""robogp: Gaussian-process robot models as Drake systems (Dalla Libera's thesis).

Layers, with dependencies pointing one way: ``diagrams`` → ``systems`` → ``models``.
"""

__version__ = "0.1.0"
