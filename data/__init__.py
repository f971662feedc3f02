"""Data shipped with groundling (maps, corpora), installed as package data; see groundling.resources."""
