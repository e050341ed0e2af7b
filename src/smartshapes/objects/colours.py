"""The species colours of the library's objects (thesis 3.4.4.5, the colour grammar).

One module for every colour constant the object builders and the grammars share (RGB in
[0, 1]): the bark and default foliage of a tree, the foliage colours a forest's trees are drawn
from, and a bird's colour. The colour grammar checks bark against :data:`BARK` (paint never
changes it) and repaints foliage from :data:`FOLIAGE`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BARK", "FOLIAGE", "TREE_FOLIAGE", "BIRD_COLOUR"]

#: bark colour of the library's trees (RGB in [0, 1]); paint never changes it (3.4.4.5)
BARK = np.array([0.45, 0.31, 0.19])
#: default foliage colour
FOLIAGE = np.array([0.27, 0.55, 0.22])
#: foliage colours the forest generator draws from (RGB in [0, 1])
TREE_FOLIAGE = np.array([[0.27, 0.55, 0.22], [0.20, 0.47, 0.20], [0.35, 0.58, 0.25], [0.24, 0.50, 0.30]])
#: colour of a flock's birds
BIRD_COLOUR = np.array([0.15, 0.15, 0.18])
