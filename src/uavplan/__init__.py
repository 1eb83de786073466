"""uavplan: coordinated multi-UAV trajectory planning and replanning with Max-Min ACO."""

__version__ = "0.1.0"
