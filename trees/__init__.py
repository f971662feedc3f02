"""The task trees shipped with groundling, installed as package data (see groundling.resources)."""
