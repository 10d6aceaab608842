"""inferact.viz"""
