"""edem: discrete element simulation of charged, polarisable ellipsoidal particles."""

__version__ = "0.1.0"
