"""capskin: capacitive proximity and contact sensing for robot arms with conductive-fabric skin."""

__version__ = "0.1.0"
