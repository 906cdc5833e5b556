"""Visualisation: Rerun recordings of what deixis saw and decided (optional dependency ``deixis[viz]``).

Nothing in the core imports this room; it imports whatever it draws.
"""
