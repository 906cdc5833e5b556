"""Simulation: synthetic people pointing with known errors, synthetic scenes, rendered RGB-D frames.

Used by tests, the demo, and experiments the real data cannot cover; every figure made from it says so.
"""
