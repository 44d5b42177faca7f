"""Presentation: figures, the block diagram and the Meshcat animation. Importing it
never changes matplotlib's backend.
"""
