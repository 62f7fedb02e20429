"""The folders of the annotator's side panel, one module each; annotate.view puts them together."""
