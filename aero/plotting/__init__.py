"""The solver's figures (PNG, written atomically; matplotlib is imported only when drawing).

Modules: ``propeller`` (the paper's Figs. 5, 6, 8, 9), ``panel`` (meshes and panel loads),
``database`` (Figs. 26-28 of a database), ``span`` (spanwise load sheets).
"""
