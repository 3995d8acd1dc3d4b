"""Visualisation of pinhop runs: Meshcat playback as one HTML file, and the paper's figures.

``pinhop_viz`` imports ``pinhop``; ``pinhop`` never imports ``pinhop_viz``.
"""

from pinhop_viz.figures import make_figures, write_figures
from pinhop_viz.meshcat_html import paper_to_meshcat, record_html

__all__ = ["make_figures", "paper_to_meshcat", "record_html", "write_figures"]
