"""inferact.eval"""
