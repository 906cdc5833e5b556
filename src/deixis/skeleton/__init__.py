"""Skeletons (paper Sec. 3): the joint vocabulary, single poses, and (see submodules) streams and readers."""

from deixis.skeleton.joints import ARMS, Joint, arm_joint, parse_joint
from deixis.skeleton.pose import Pose

__all__ = ["ARMS", "Joint", "Pose", "arm_joint", "parse_joint"]
