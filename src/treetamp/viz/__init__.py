"""viz layer: plan replay to GIF/MP4 and in PyBullet's window, search-tree pictures.

replay.py (segments -> timed poses) · camera.py (framing, TinyRenderer) · frames.py (render a
replay) · video.py (GIF/MP4 writers) · gui.py (--gui) · tree_plot.py (tree JSON -> PNG/SVG) ·
cli.py (the pieces treetamp/cli.py wires in). Nothing here runs during a solve.
"""

