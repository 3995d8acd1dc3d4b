"""Visualisation of pinhop runs: Meshcat playback as one HTML file, and the paper's figures.

``viz`` imports ``pinhop``; ``pinhop`` never imports ``viz``.
"""

from viz.figures import make_figures, write_figures
from viz.meshcat_html import paper_to_meshcat, record_html

__all__ = ["make_figures", "paper_to_meshcat", "record_html", "write_figures"]
