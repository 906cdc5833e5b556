"""Pose estimation backends (today's skeleton trackers): 2D landmarks lifted to 3D joints with depth."""
