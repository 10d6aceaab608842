"""Motions: loaders, the motion library, procedural motions, kinematic contact estimates."""
