"""Gausslab: calibration laboratory software for coil systems and magnetometers."""
__version__ = "0.1.0"
