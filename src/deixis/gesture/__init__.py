"""Pointing gesture recognition (paper Sec. 3.2) over skeleton streams."""
