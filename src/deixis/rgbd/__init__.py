"""The whole flow on RGB-D: colour+depth frames -> pose -> gesture -> objects -> which one, or a question.

This is what a robot with an RGB-D camera runs (paper Fig. 1), live or on recordings:
:mod:`deixis.rgbd.sources` reads frames (a folder of PNG pairs, a ROS 2 / ROS 1 bag with image topics),
:mod:`deixis.rgbd.pipeline` runs MediaPipe pose (lifted with depth), the gesture recogniser, tabletop
/ floor segmentation and the resolver, and :mod:`deixis.rgbd.annotate` draws the answer.
"""
