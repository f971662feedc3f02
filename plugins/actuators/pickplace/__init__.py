"""Pick-and-place from language: grounding a description in the objects seen, and putting the chosen ones in the bin."""
