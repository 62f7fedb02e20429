"""annotate: the Viser web annotator for grasp rectangles in unified grasp files."""
