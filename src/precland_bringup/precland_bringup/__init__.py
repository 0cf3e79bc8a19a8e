"""The system layer: the only package that imports more than one algorithm package."""
