"""inferact.harness"""
