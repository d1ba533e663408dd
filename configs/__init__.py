"""Experiment configs and the object families, shipped as package data."""
