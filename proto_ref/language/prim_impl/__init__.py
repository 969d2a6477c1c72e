"""Implementations of the primitive table's entries, by theme.

``primitives.py`` imports these modules and attaches their functions to the
table's entries; nothing else should import them directly (go through
``primitives.lookup(name).impl``). They depend on numpy only.
"""
