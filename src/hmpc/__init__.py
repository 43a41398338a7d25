"""hmpc: hierarchical MPC of UAVs for passive emitter localization."""
__version__ = "0.1.0"
