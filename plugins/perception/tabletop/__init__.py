"""Tabletop perception: the table plane, object segments above it, colour and shape features, attribute classifiers."""
