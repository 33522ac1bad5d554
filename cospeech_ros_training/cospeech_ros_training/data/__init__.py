"""Datasets: corpus discovery, feature/pose extraction, split and scalers."""
