"""inferact.sim"""
