"""inferact: physics-based scene layout generation from human motion (INFERACT, SIGGRAPH 2024)."""

__version__ = "0.1.0"
