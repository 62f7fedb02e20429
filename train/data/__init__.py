"""Torch datasets over unified grasp files, one per kind of network input."""
