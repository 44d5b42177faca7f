"""One colour style, the paper's: cylinder 1 red, cylinder 2 blue, references black.

In the pressure figures (the paper's Figs. 8-10) chamber a is red and chamber b blue.
"""

COLOURS = ("tab:red", "tab:blue")
REFERENCE = "k"
DPI = 110
