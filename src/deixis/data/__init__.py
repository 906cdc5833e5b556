"""Datasets (paper Sec. 6): the labelled pointing-trials layout and converters (ATHCC, ...)."""
