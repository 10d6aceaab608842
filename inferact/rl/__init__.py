"""inferact.rl"""
