"""Figures in the style of the paper's Figs. 12 and 13 from a decisions stream (`stream`, `figures`)."""
