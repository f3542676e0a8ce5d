"""Seeing bodies and motion: off-screen rendering, live viewers, colour palettes and
mesh files. Used by every chapter's figures and notebooks.

| module | what |
|---|---|
| ``render`` | pyvista off-screen rendering (matplotlib fallback), filmstrips, GIFs |
| ``viewer`` | live widgets in JupyterLab, still images under nbval |
| ``palettes`` | perceptual (Oklch) colours for joints, classes and scalars |
| ``export`` | OBJ, PLY and GLB files, read with every declared size checked |
"""
