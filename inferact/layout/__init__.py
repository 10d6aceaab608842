"""INFERACT's scene layout generator pi_S and the dual optimisation with the imitation controller."""
