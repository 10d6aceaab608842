"""Baselines compared against INFERACT in Table 1 (SUMMON and SUMMON-in-physics)."""
