"""Pose estimation (today's skeleton trackers): MediaPipe 2D landmarks lifted to 3D joints with depth.

:mod:`deixis.pose.mediapipe` runs the model (optional dependency ``deixis[pose]``, imported lazily);
:mod:`deixis.pose.lift` turns landmarks plus an aligned depth image into camera-frame joints.
"""
