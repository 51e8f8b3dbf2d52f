"""gaitlab: distributed co-evolution of walking gaits for simulated modular robots."""

__version__ = "0.1.0"
