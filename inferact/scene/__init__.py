"""inferact.scene"""
