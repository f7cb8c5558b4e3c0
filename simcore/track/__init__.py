"""The track: its irregularity samples (spectra, generation, statistics)."""
