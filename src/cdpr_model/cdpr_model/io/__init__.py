"""Readers and writers of other tools' robot descriptions (ROS-free)."""
from .caspr import CasprModel, load_caspr, read_caspr, write_caspr

__all__ = ["CasprModel", "load_caspr", "read_caspr", "write_caspr"]
